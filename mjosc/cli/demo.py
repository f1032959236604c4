"""``mjosc demo``: the rolling disk against its kinematic twin, as a video, with the run's metrics.

    mjosc demo                      # writes mjosc_demo.mp4 in the current directory
    mjosc demo --out demo.gif --size 640x360 --fps 15 --camera fit   # about 0.3 MB

The standard run: the ideal rolling disk from (1, 1, 0.5) to the origin, eps = 0.5,
15 s, sampled mode.  ``mjosc demo --robot diffdrive --preset realistic --camera fit --out
turtlebot.gif`` shows the TurtleBot3 Burger parking within its limits (the limit-aware
design, planned from the start: no eps) next to its kinematic twin.  It is ``mjosc render --robot disk --start 1,1,0.5 --eps 0.5
--duration 15 --out mjosc_demo.mp4``; every option of ``mjosc render`` can change it, and
all of them are checked before the simulation runs.  A GIF is smallest with ``--camera fit``
(a still background: each frame stores only the pixels that changed).
"""

from __future__ import annotations

from mjosc.cli.render import add_video_arguments, report, video_options
from mjosc.cli.run import add_run_arguments, run_from_args
from mjosc.errors import MjoscError

DEMO_RUN = {"robot": "disk", "preset": "ideal", "start": "1,1,0.5", "goal": "0,0,0",
            "duration": "15", "mode": "sampled"}
DEMO_EPS = "0.5"  # eq. S1's interval; the limit-aware design (limits fit) plans its own intervals
DEMO_OUT = "mjosc_demo.mp4"


def add_arguments(parser) -> None:
    add_run_arguments(parser, defaults=DEMO_RUN)
    add_video_arguments(parser, out_default=DEMO_OUT)
    parser.add_argument("--json", action="store_true", help="print the run's metrics as JSON after the video")


def _takes_the_default_eps(args) -> bool:
    """Whether the run is eq. S1 at a literal eps: ``--limits`` not resolving to fit, as the run resolves it."""
    if args.fit_limits:
        return False  # eps and gamma chosen from the robot's limits
    if args.robot == "car":
        return args.preset == "ideal"  # the realistic car needs a longer eps; its run says which
    from mjosc.physics.limit_aware import check_limits
    from mjosc.physics.robots import make_robot

    try:
        robot = make_robot(args.robot, preset=args.preset, **({"chassis": args.chassis} if args.chassis else {}))
        return check_limits(args.limits, robot) != "fit"
    except MjoscError:
        return True  # the run refuses the options, naming the flags


def main(args) -> int:
    video = video_options(args)
    if args.eps is None and _takes_the_default_eps(args):
        args.eps = DEMO_EPS
    run = run_from_args(args, progress=not args.quiet)
    return report(args, run, video)
