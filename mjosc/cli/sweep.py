"""``mjosc sweep``: many closed loops over lists of parameters and starts, into one resumable table.

    mjosc sweep --robot disk --preset realistic --starts 1000 --seed 0 --eps 0.5,1 --gamma 1 \\
        --friction 0.6,1.0 --duration 20 --out DIR
    mjosc sweep --robot kinematic --mode classical --grid=-1:1:21,-1:1:21,0 --eps 0.5,1,2 --duration 20 --out DIR

Writes DIR/results.csv (one row per run), DIR/sweep.json (the parameters),
DIR/summary.md and the figures.  Interrupted (Ctrl-C: exit 130, SIGTERM: 143),
the same command continues where it stopped; ``--fresh`` starts over.  Exit 2
on bad input (before any run) or when DIR holds a sweep with other parameters.
"""

from __future__ import annotations

import sys
import time

from mjosc.cli import end_interrupted
from mjosc.cli._parse import floats
from mjosc.errors import MjoscError, Terminated


def add_arguments(parser) -> None:
    from mjosc.benchmark.executors import EXECUTORS
    from mjosc.benchmark.sweep import ROBOT_NAMES
    from mjosc.physics.names import CHASSIS, LIMIT_MODES, PRESETS
    from mjosc.theory.design import BRANCHES

    parser.add_argument("--robot", required=True, choices=ROBOT_NAMES,
                        help="a MuJoCo robot, or the ideal kinematic model (Brockett coordinates)")
    parser.add_argument("--preset", default=None, choices=PRESETS,
                        help="MuJoCo contact and actuator settings (default ideal)")
    parser.add_argument("--mode", default="sampled", help="comma-separated: sampled, classical (default sampled)")
    parser.add_argument("--eps", required=True, help="comma-separated sampling intervals (s)")
    parser.add_argument("--gamma", default="1", help="comma-separated Lyapunov scales (1/s; default 1)")
    parser.add_argument("--friction", default=None, help="comma-separated wheel friction coefficients "
                        "(default: the preset's)")
    parser.add_argument("--mass", default=None, help="comma-separated total robot masses in kg (default: the model's)")
    parser.add_argument("--duration", required=True, help="simulated time per run (s)")
    parser.add_argument("--goal", default="0,0,0", metavar="X,Y,TH", help="goal pose (default 0,0,0)")
    parser.add_argument("--starts", default=None, help="number of seeded random starts")
    parser.add_argument("--seed", default="0", help="seed of the random starts (default 0)")
    parser.add_argument("--radius", default="0.5:1", metavar="R_MIN:R_MAX",
                        help="seeded starts lie in this annulus around the goal, uniform in area (m; default 0.5:1)")
    parser.add_argument("--grid", default=None, metavar="X0:X1:NX,Y0:Y1:NY,TH",
                        help="starts on a grid of the plane at heading TH (instead of --starts)")
    parser.add_argument("--branch", default=None, choices=BRANCHES,
                        help="amplitude root (default: min sampled, + classical)")
    parser.add_argument("--chassis", default=None, choices=CHASSIS, help="diffdrive chassis")
    parser.add_argument("--limits", default=None, choices=LIMIT_MODES,
                        help="the MuJoCo runs' limits, as `mjosc run --limits` (default: fit on a preset with "
                             "limits, off without)")
    parser.add_argument("--rtol", default="1e-10", help="kinematic classical mode: ODE relative tolerance")
    parser.add_argument("--atol", default="1e-12", help="kinematic classical mode: ODE absolute tolerance")
    parser.add_argument("--chunk-size", default=None, help="runs per chunk, the unit of work and of saving "
                        "(default 8; 64 for a sampled-only kinematic sweep)")
    parser.add_argument("--workers", default=None, help="worker processes or Ray CPUs (default: all cores)")
    parser.add_argument("--executor", default="local", choices=EXECUTORS,
                        help="local processes (default) or Ray tasks (pip install 'mjosc[ray]')")
    parser.add_argument("--address", default=None, help="Ray cluster address (default: start a local Ray)")
    parser.add_argument("--out", required=True, help="output directory (resumed if it holds this sweep)")
    parser.add_argument("--fresh", action="store_true", help="discard DIR's results and start over")
    parser.add_argument("--no-figures", action="store_true", help="write the table and summary only")


def _grid(text: str) -> dict:
    parts = text.split(",")
    if len(parts) != 3 or any(len(p.split(":")) != 3 for p in parts[:2]):
        raise MjoscError(f"--grid must be X0:X1:NX,Y0:Y1:NY,TH (e.g. -1:1:21,-1:1:21,0), got {text!r}")
    x, y = (floats(p.replace(":", ","), name="--grid", length=3) for p in parts[:2])
    theta = floats(parts[2], name="--grid heading", length=1)[0]
    return {"kind": "grid", "x": x, "y": y, "theta": theta}


def _starts(args) -> dict:
    if (args.grid is None) == (args.starts is None):
        raise MjoscError("give either --starts N (seeded random starts) or --grid X0:X1:NX,Y0:Y1:NY,TH")
    if args.grid is not None:
        return _grid(args.grid)
    radius = floats(args.radius.replace(":", ","), name="--radius", length=2)
    return {"kind": "seeded", "count": floats(args.starts, name="--starts", length=1)[0],
            "seed": floats(args.seed, name="--seed", length=1)[0], "radius": radius}


def spec_from_args(args):
    from mjosc.benchmark.sweep import make_spec

    if args.robot == "kinematic" and args.preset is not None:
        raise MjoscError("--preset is a MuJoCo setting; drop it for --robot kinematic")
    lists = {name: (None if getattr(args, name) is None else floats(getattr(args, name), name=f"--{name}"))
             for name in ("friction", "mass")}
    return make_spec(
        args.robot, preset=args.preset, modes=[m.strip() for m in args.mode.split(",")],
        eps=floats(args.eps, name="--eps"), gamma=floats(args.gamma, name="--gamma"), duration=
        floats(args.duration, name="--duration", length=1)[0], goal=floats(args.goal, name="--goal", length=3),
        starts=_starts(args), branch=args.branch, chassis=args.chassis, limits=args.limits,
        rtol=floats(args.rtol, name="--rtol", length=1)[0], atol=floats(args.atol, name="--atol", length=1)[0],
        chunk_size=None if args.chunk_size is None else floats(args.chunk_size, name="--chunk-size", length=1)[0],
        **lists)


def main(args) -> int:
    from mjosc import checks
    from mjosc.benchmark.sweep import plan_runs, run_sweep, saved_runs

    spec = spec_from_args(args)
    workers = None if args.workers is None else checks.whole_number(
        floats(args.workers, name="--workers", length=1)[0], "--workers", minimum=1)
    total = len(plan_runs(spec))
    began = time.perf_counter()
    try:
        result = run_sweep(spec, args.out, executor=args.executor, workers=workers, address=args.address,
                           fresh=args.fresh, progress=True, figures=not args.no_figures)
    except KeyboardInterrupt as stop:  # Ctrl-C, or SIGTERM as mjosc.errors.Terminated (the CLI's handler)
        why, code = ("terminated", 143) if isinstance(stop, Terminated) else ("interrupted", 130)
        print(f"mjosc sweep: {why}; {saved_runs(args.out)} of {total} runs saved in {args.out}/results.csv; "
              "the same command resumes", file=sys.stderr)
        return end_interrupted(code)
    rows = result.rows
    converged = sum(row["converged"] == 1 for row in rows)
    failed = sum(row["failed"] == 1 for row in rows)
    print(f"{len(rows)} runs ({result.computed} now, {result.reused} resumed) in "
          f"{time.perf_counter() - began:.1f} s: {converged} converged, {failed} failed; "
          f"{args.out}/results.csv, summary.md" + "".join(f", {p.name}" for p in result.figures))
    return 0
