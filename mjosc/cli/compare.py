"""``mjosc compare``: controllers on the same seeded starts of a Gymnasium environment."""

from __future__ import annotations

import math
import shlex
import sys

from mjosc._io import check_output_dir, output_dir
from mjosc.checks import whole_number
from mjosc.cli._parse import positive
from mjosc.errors import MjoscError

MAX_STARTS = 100_000  # episodes are run and kept in memory per start and controller
MAX_EPISODE_STEPS = 1_000_000
MAX_JOBS = 256


def add_arguments(parser) -> None:
    parser.add_argument("--env", default="mjosc/Unicycle-v0",
                        help="environment id (default mjosc/Unicycle-v0; also mjosc/RollingDisk-v0, mjosc/DiffDrive-v0)")
    parser.add_argument("--controllers", default="oscillating,polar,pomet,homogeneous",
                        help="comma-separated: oscillating, polar, pomet, homogeneous, ppo "
                             "(default oscillating,polar,pomet,homogeneous)")
    parser.add_argument("--starts", type=int, default=10, help="number of seeded starts (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the starts (default 0)")
    parser.add_argument("--out", required=True, help="output directory for results.csv, summary.md and plots")
    parser.add_argument("--jobs", type=int, default=None, help="worker processes (default min(2, CPUs))")
    parser.add_argument("--preset", default=None, help="robot preset for the MuJoCo envs: ideal or realistic")
    parser.add_argument("--eps", type=float, default=None, help="sampling interval of the env's phase clock (default 1)")
    parser.add_argument("--max-steps", type=int, default=None, help="episode length in steps (default: the env's)")
    parser.add_argument("--ppo-policy", default=None,
                        help="saved PPO policy .zip for the ppo controller (default: the policy shipped with mjosc)")
    parser.add_argument("--set", action="append", default=[], metavar="CONTROLLER.GAIN=VALUE",
                        help="a controller gain, e.g. oscillating.mode=classical or oscillating.gamma=0.5 "
                             "(repeatable; names as in the controller's docstring)")
    parser.add_argument("--traces", action="store_true",
                        help="also write traces.npz: per-step position/heading errors and commands of every episode")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def parse_gains(items) -> dict:
    """["oscillating.gamma=0.5", ...] -> {"oscillating": {"gamma": 0.5}}; numbers become floats."""
    gains: dict = {}
    for item in items:
        key, sep, value = item.partition("=")
        name, dot, gain = key.partition(".")
        if not sep or not dot or not name or not gain or not value:
            raise MjoscError(f"--set needs CONTROLLER.GAIN=VALUE (e.g. oscillating.gamma=0.5), got {item!r}")
        try:
            parsed = float(value)
        except ValueError:
            parsed = value
        else:
            if not math.isfinite(parsed):
                raise MjoscError(f"--set {item!r}: the value must be finite")
        gains.setdefault(name.strip(), {})[gain.strip()] = parsed
    return gains


def _checked_options(args):
    """The counts and the output folder, checked before any episode (the library names no CLI flags)."""
    whole_number(args.seed, "--seed", minimum=0)
    whole_number(args.starts, "--starts", minimum=1, maximum=MAX_STARTS)
    if args.max_steps is not None:
        whole_number(args.max_steps, "--max-steps", minimum=1, maximum=MAX_EPISODE_STEPS)
    if args.jobs is not None:
        whole_number(args.jobs, "--jobs", minimum=1, maximum=MAX_JOBS)
    return check_output_dir(args.out, "--out")


def _env_options(args) -> dict:
    env_kwargs = {}
    if args.preset is not None:
        if args.env == "mjosc/Unicycle-v0":
            raise MjoscError("--preset applies to the MuJoCo envs (mjosc/RollingDisk-v0, mjosc/DiffDrive-v0) only")
        env_kwargs["preset"] = args.preset
    if args.eps is not None:
        env_kwargs["eps"] = positive(args.eps, name="--eps")
    if args.max_steps is not None:
        env_kwargs["max_episode_steps"] = args.max_steps  # the library lengthens DiffDrive's own episodes too
    return env_kwargs


def main(args) -> int:
    from mjosc.benchmark.compare import compare
    from mjosc.benchmark.results import summary_table

    out = _checked_options(args)
    env_kwargs = _env_options(args)
    params = parse_gains(args.set)
    if args.ppo_policy is not None:
        params.setdefault("ppo", {})["policy"] = args.ppo_policy
    command = "mjosc " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:2] == ["compare"] else None
    with output_dir(out, "--out"):  # a failed compare leaves no empty folder
        result = compare(args.env, args.controllers, starts=args.starts, seed=args.seed, out=out,
                         env_kwargs=env_kwargs, controller_params=params, jobs=args.jobs,
                         progress=not args.quiet, command=command, traces=args.traces)
    print(summary_table(result["summary"]))
    print("wrote " + ", ".join(str(p) for p in result["files"].values()))
    return 0
