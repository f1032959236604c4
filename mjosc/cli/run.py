"""``mjosc run``: a MuJoCo robot in closed loop against its kinematic twin; prints the metrics.

    mjosc run --robot disk --start 1,1,0.5 --eps 0.5 --duration 20
    mjosc run --robot diffdrive --preset realistic --start 1,1,0.5 --duration 40 --json
    mjosc run --robot diffdrive --preset realistic --start 1,1,0.5 --eps 2 --duration 40
    mjosc run --robot diffdrive --preset realistic --start 1,1,0.5 --fit-limits --duration 75
    mjosc run --robot car --start 0.4,0.3,0.3 --eps 2 --duration 12

On a preset with limits (realistic) the limit-aware design is the default
(``--limits fit``): without ``--eps`` the transient is planned from the start;
a given ``--eps`` is the base interval, each interval stretched only as far as
the limits need (``interval_lengths`` in the JSON).  ``--limits clip`` runs eq. S1
at the literal eps with clipped commands (the behaviour before the limit-aware
design), ``--limits off`` eq. S1 at the literal eps without clipping.

The car runs the degree-2 design (:func:`mjosc.physics.car_loop.run_car_loop`, sampled
mode, period stepping); its start may give the steering angle as a fourth value, and
its gamma defaults to 0.5 / eps.

Exit code 0 after a completed run (converged or not: see the ``converged``
metric), 1 when MuJoCo reset the simulation (bad acceleration) or the state
became non-finite, 2 on bad input.
"""

from __future__ import annotations

import json

from mjosc.cli._parse import floats, number
from mjosc.errors import MjoscError


def add_run_arguments(parser, *, defaults: dict | None = None) -> None:
    """The run's options (as ``mjosc run``); ``defaults`` makes them optional (``mjosc demo``).

    The choices come from the registries' names (robots, presets, modes, branches, steppings),
    which import without MuJoCo.
    """
    from mjosc.physics.names import CHASSIS, LIMIT_MODES, PRESETS, ROBOT_NAMES, SENSING_KINDS, STEPPINGS
    from mjosc.theory.design import BRANCHES
    from mjosc.theory.feedback import MODES

    defaults = defaults or {}

    def option(name, **kwargs):
        key = name.lstrip("-").replace("-", "_")
        if key in defaults:
            kwargs["default"] = defaults[key]
        elif kwargs.get("default") is None and not kwargs.get("optional"):
            kwargs["required"] = True
        kwargs.pop("optional", None)
        if kwargs.get("default") is not None:
            kwargs["help"] = f"{kwargs['help']} (default {kwargs['default']})"
        parser.add_argument(name, **kwargs)

    option("--robot", choices=ROBOT_NAMES, help="which MuJoCo robot")
    option("--preset", default="ideal", choices=PRESETS, help="contact and actuator settings")
    option("--start", metavar="X,Y,TH", help="start pose in the world frame (car: X,Y,TH[,PHI])")
    option("--goal", default="0,0,0", metavar="X,Y,TH", help="goal pose")
    option("--eps", optional=True,
           help="sampling interval in seconds. With --limits fit (the default on a preset with limits) the base "
                "interval: each interval lasts eps or as much longer as the limits need (interval_lengths in the "
                "JSON); omit it there to plan the transient from the start. With --limits clip/off eq. S1's literal "
                "interval (required, unless --fit-limits)")
    option("--gamma", optional=True,
           help="Lyapunov scale, V = gamma |x|^2 / 2; one interval maps x to (1 - gamma eps) x (default 1; "
                "1 / eps, deadbeat, with --limits fit; car: 0.5 / eps)")
    option("--duration", help="simulated time in seconds")
    option("--mode", default="sampled", choices=MODES,
           help="gains frozen at sampling instants or re-evaluated continuously")
    parser.add_argument("--branch", default=None, choices=BRANCHES,
                        help="amplitude root (default: min sampled, + classical)")
    parser.add_argument("--chassis", default=None, choices=CHASSIS,
                        help="diffdrive or car chassis (default planar for ideal, free for realistic)")
    parser.add_argument("--stepping", default="period", choices=STEPPINGS,
                        help="period: the command follows the sensors every control period (default); interval: "
                             "each sampling interval stepped open loop on the predicted path (sampled mode, faster)")
    parser.add_argument("--limits", default=None, choices=LIMIT_MODES,
                        help="fit: the limit-aware design (default on a preset with limits: windowed intervals "
                             "time-scaled to the wheel rim speed and accelerations, re-planned from the measured "
                             "pose at every interval end); clip: eq. S1 at the literal eps, commands clipped; off: "
                             "eq. S1 at the literal eps, not clipped (default without limits)")
    parser.add_argument("--fit-limits", action="store_true",
                        help="eq. S1 with gamma and eps chosen so that the predicted peaks of |v|, |w| stay within "
                             "the robot's limits (implies --limits clip unless given; not with --eps or --gamma)")
    parser.add_argument("--tol-position", default="0.01", help="position tolerance in m (default 0.01)")
    parser.add_argument("--tol-heading", default="0.02", help="heading tolerance in rad (default 0.02)")
    parser.add_argument("--sensing", default="ground_truth", choices=SENSING_KINDS,
                        help="the pose the limit-aware controller sees: ground_truth (default) or odometry "
                             "(wheel encoders and the gyro, with its drift)")
    parser.add_argument("--pose-noise", default="0,0", metavar="M,RAD",
                        help="standard deviations of Gaussian noise on the sensed position and heading (default 0,0)")


def add_arguments(parser) -> None:
    add_run_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print the metrics as JSON")


#: The API's parameter names as ``mjosc run`` spells them, for its error messages.
FLAGS = {name: "--" + name.replace("_", "-") for name in (
    "robot", "preset", "start", "goal", "eps", "gamma", "duration", "mode", "branch", "chassis", "stepping",
    "limits", "fit_limits", "tol_position", "tol_heading", "sensing", "pose_noise")}


def run_options(args) -> dict:
    """The keyword arguments of the run the options describe: numbers parsed, nothing checked yet
    (:func:`~mjosc.physics.closed_loop.run_closed_loop` checks them all, once, before any work)."""
    options = {name: floats(text, name=FLAGS[name])
               for name, text in (("start", args.start), ("goal", args.goal), ("pose_noise", args.pose_noise))}
    options.update({name: None if text is None else number(text, name=FLAGS[name])
                    for name, text in (("eps", args.eps), ("gamma", args.gamma), ("duration", args.duration),
                                       ("tol_position", args.tol_position), ("tol_heading", args.tol_heading))})
    options.update(preset=args.preset, mode=args.mode, branch=args.branch, fit_limits=args.fit_limits,
                   stepping=getattr(args, "stepping", "period"), limits=args.limits, sensing=args.sensing)
    if args.chassis is not None:
        options["robot_options"] = {"chassis": args.chassis}
    return options


def run_from_args(args, *, progress: bool = True):
    """The closed-loop run the options describe (``mjosc run``, ``render``, ``demo``); its errors name the flags."""
    options = run_options(args)
    try:
        if args.robot == "car":
            return _car_run(args, options, progress)
        from mjosc.physics.closed_loop import run_closed_loop

        return run_closed_loop(args.robot, progress=progress, **options)
    except MjoscError as exc:
        raise exc.renamed(FLAGS) from None


def _car_run(args, options, progress):
    """The car's run: the degree-2 design in sampled mode, stepped period by period."""
    from mjosc.physics.car_loop import run_car_loop

    for flag, given in (("--mode classical", args.mode != "sampled"), ("--fit-limits", args.fit_limits),
                        ("--stepping interval", options["stepping"] != "period"),
                        ("--limits", args.limits is not None), ("--sensing or --pose-noise",
                                                                 args.sensing != "ground_truth" or any(
                                                                     options["pose_noise"]))):
        if given:
            raise MjoscError(f"{flag} is not available for the car (the degree-2 design runs sampled, period "
                             "by period); drop it")
    keep = ("preset", "start", "goal", "eps", "duration", "gamma", "branch", "tol_position", "tol_heading",
            "robot_options")
    return run_car_loop("car", progress=progress, **{name: options[name] for name in keep if name in options})


def main(args) -> int:
    run = run_from_args(args, progress=not args.json)
    if args.json:
        print(json.dumps(run.metrics, indent=2))
    else:
        print(run.summary())
    return 1 if run.failure else 0
