"""The ideal disk between starts up to 2 m from the goal: which settings keep the interval prediction <= 1 cm?

Runs the ideal rolling disk from 8 starts (goal the origin, gamma 1, 20 s) at
eps 0.5 and 1 for each variant of the ideal preset, and reports
``interval_prediction_error_max`` (cm) of every run, the published numbers of
the standard run from (1, 1, 0.5) (max deviation from the twin at eps 0.25,
0.5 and 1, the demo's lateral slip rms at eps 0.5) and the wall time of the
variant's 19 runs.

The loop holds (v, w) over each 2 ms control period, v = u2 + across u1 with ``across`` taken at
the period's start or (the preset's ``speed_lead`` 0.5) predicted to its midpoint
(:func:`mjosc.physics.control.command`).
A last block needs no MuJoCo: the *command floor*, the gap between the held-u prediction and
the exact unicycle under held (v, w) (arcs), whatever the physics.  With ``across`` taken at
the period's start (the loop before) it scales with the period; at the midpoint it vanishes
to second order.

    python scripts/ideal_disk_study.py [--out docs/ideal_disk_study.md] [--duration 20]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from mjosc._io import atomic_path
from mjosc.envs.base import arc_step
from mjosc.physics.closed_loop import run_closed_loop
from mjosc.physics.control import sampled_controls
from mjosc.physics.robots import RollingDisk
from mjosc.physics.twin import held_flow, make_feedback
from mjosc.unicycle.coords import brockett_to_pose, pose_to_brockett

STARTS = ((2.0, 0.0, 0.0), (1.5, -1.2, 2.5), (0.0, 2.0, 0.0), (0.0, -2.0, 1.5), (1.4, 1.4, -2.5),
          (-1.4, 1.4, 3.0), (-1.2, -1.5, -1.0), (0.5, -1.8, -3.0))
EPS = (0.5, 1.0)
STANDARD = (1.0, 1.0, 0.5)
IDEAL = RollingDisk.PRESET_TABLE["ideal"]
# The ideal preset before this study: friction 20, servos kv 30 (drive) and 20 (steer); 2 ms commands,
# v from the pose at each period's start.
BEFORE = dict(IDEAL, friction=20.0, kv_drive=30.0, kv_steer=20.0, speed_lead=0.0)
VARIANTS = {
    "before (friction 20, kv 30 / 20)": (BEFORE, {}),
    "before + noslip 10": (BEFORE, {"noslip_iterations": 10}),
    "before + friction 50": (dict(BEFORE, friction=50.0), {}),
    "before + friction 100": (dict(BEFORE, friction=100.0), {}),
    "before + kv 100 / 60": (dict(BEFORE, kv_drive=100.0, kv_steer=60.0), {}),
    "friction 100, kv 30 / 150": (dict(BEFORE, friction=100.0, kv_steer=150.0), {}),
    "friction 100, kv 20 / 150, v at the period's start": (dict(IDEAL, speed_lead=0.0), {}),
    "friction 100, kv 20 / 150, v at its midpoint (preset)": (IDEAL, {}),
    "friction 300, kv 60 / 40": (dict(BEFORE, friction=300.0, kv_drive=60.0, kv_steer=40.0), {}),
    "preset + friction 20": (dict(IDEAL, friction=20.0), {}),
    "preset + kv_drive 25": (dict(IDEAL, kv_drive=25.0), {}),
    "preset + timestep 0.25 ms": (dict(IDEAL, timestep=2.5e-4), {}),
    "preset + 1 ms commands": (dict(IDEAL, control_dt=1e-3), {}),
}


def variant_robot(params: dict, options: dict) -> RollingDisk:
    return RollingDisk.variant("ideal", params, **options)


def cm(value) -> float:
    return math.inf if value is None else 100.0 * value


def measure(robot, duration: float) -> dict:
    """The 16 prediction errors (cm), the standard run's published numbers and the wall time (s)."""
    t0 = time.perf_counter()
    errors = [[cm(run_closed_loop(robot, start=s, eps=eps, duration=duration).metrics["interval_prediction_error_max"])
               for s in STARTS] for eps in EPS]
    standard = {eps: run_closed_loop(robot, start=STANDARD, eps=eps, duration=20.0).metrics for eps in (0.25, 0.5, 1.0)}
    return dict(errors=errors, deviation={eps: cm(m["max_deviation"]["position"]) for eps, m in standard.items()},
                slip=1000 * standard[0.5]["lateral_slip_rms"], seconds=time.perf_counter() - t0)


def command_floor(start, eps: float, period: float, intervals: int = 6, midpoint: bool = False) -> float:
    """Largest gap (m) between the held-u prediction and the exact unicycle under the loop's held (v, w).

    ``across`` is the measured one at the period's start (the loop today) or, with ``midpoint``,
    the held-u prediction's at the period's midpoint (a loop that looks half a period ahead).
    """
    feedback = make_feedback(eps, 1.0, "sampled", None)
    x, y, theta = start
    n = round(eps / period)
    worst = 0.0
    for _ in range(intervals):
        state = pose_to_brockett(np.array([x, y, theta]), np.zeros(3))
        u1, u2 = sampled_controls(feedback, np.asarray(state), (np.arange(n) + 0.5) * period)
        x1, x2, x3 = held_flow(state, u1, u2, np.full(n, period))
        for k in range(n):
            if midpoint:
                half = 0.5 * period
                m1, m2 = x1[k] + half * u1[k], x2[k] + half * u2[k]
                across = 0.5 * (x3[k] + half * (u1[k] * x2[k] - u2[k] * x1[k]) + m1 * m2)
            else:
                across = x * math.sin(theta) - y * math.cos(theta)
            x, y, theta = arc_step((x, y, theta), u2[k] + across * u1[k], u1[k], period)
        predicted = brockett_to_pose(np.array([[x1[-1], x2[-1], x3[-1]]]))[0]
        worst = max(worst, math.hypot(predicted[0] - x, predicted[1] - y))
    return worst


def timing(repeat: int = 5) -> str:
    """Wall time of the preset before and now, interleaved, medians of ``repeat``: bare physics steps
    (the first command held) and the standard closed loop (eps 0.5, 20 s)."""
    robots = {"before": variant_robot(BEFORE, {}), "preset": RollingDisk(preset="ideal")}
    step, loop = {name: [] for name in robots}, {name: [] for name in robots}
    for _ in range(repeat):
        for name, robot in robots.items():
            data = robot.make_data()
            robot.set_pose(data, STANDARD, v=1.0, w=1.0)
            data.ctrl[:] = robot.ctrl_for(1.0, 1.0)
            t0 = time.perf_counter()
            mujoco.mj_step(robot.model, data, nstep=20000)
            step[name].append((time.perf_counter() - t0) / 20000)
            t0 = time.perf_counter()
            run_closed_loop(robot, start=STANDARD, eps=0.5, duration=20.0)
            loop[name].append(time.perf_counter() - t0)
    parts = [f"{name}: physics step {1e6 * np.median(step[name]):.1f} us, closed loop (1, 1, 0.5), eps 0.5, 20 s: "
             f"{np.median(loop[name]):.2f} s" for name in robots]
    ratio = np.median(np.array(loop["preset"]) / np.array(loop["before"]))
    return "; ".join(parts) + f"; closed loop now / before {ratio:.2f} (median of {repeat}, interleaved)"


def _floor_cm(value: float) -> str:
    """A floor in cm: two decimals, or two significant digits below 0.005 cm (0 below a nanometre)."""
    value = 100 * value
    return "0" if value < 1e-7 else (f"{value:.2f}" if value >= 0.005 else f"{value:.2g}")


def table(results: dict, floors: dict) -> str:
    starts = " | ".join(f"({s[0]:g}, {s[1]:g}, {s[2]:g})" for s in STARTS)
    lines = [
        f"| variant | max | eps 0.5: {starts} | eps 1: {starts} | max dev. eps 0.25 / 0.5 / 1 (cm) "
        "| lateral slip rms, eps 0.5 (mm/s) | wall (s) |",
        "|---|---|" + "---|" * (2 * len(STARTS)) + "---|---|---|",
    ]
    for name, r in results.items():
        cells = [f"{v:.2f}" for row in r["errors"] for v in row]
        dev = " / ".join(f"{r['deviation'][e]:.3g}" for e in (0.25, 0.5, 1.0))
        worst = max(max(row) for row in r["errors"])
        lines.append(f"| {name} | **{worst:.2f}** | " + " | ".join(cells) + f" | {dev} | {r['slip']:.3g} | "
                     f"{r['seconds']:.1f} |")
    for label, rows in floors.items():
        cells = [_floor_cm(v) for row in rows for v in row]
        lines.append(f"| command floor, {label} (no MuJoCo) | **{_floor_cm(max(max(row) for row in rows))}** | "
                     + " | ".join(cells) + " | | | |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run (default 20)")
    parser.add_argument("--out", type=Path, default=None, help="also write the markdown table here")
    args = parser.parse_args()
    results = {}
    for name, (params, options) in VARIANTS.items():
        results[name] = measure(variant_robot(params, options), args.duration)
        r = results[name]
        print(f"{name}: max {max(max(row) for row in r['errors']):.2f} cm, deviation {r['deviation']}, "
              f"{r['seconds']:.1f} s", file=sys.stderr, flush=True)
    floors = {f"{1000 * period:g} ms period": [[command_floor(s, eps, period) for s in STARTS] for eps in EPS]
              for period in (2e-3, 1e-3, 5e-4)}
    floors["2 ms period, across at its midpoint"] = [[command_floor(s, eps, 2e-3, midpoint=True) for s in STARTS]
                                                     for eps in EPS]
    load = " ".join(f"{v:.2f}" for v in os.getloadavg())
    text = (f"interval_prediction_error_max (cm) of the ideal disk, goal the origin, gamma 1, {args.duration:g} s "
            f"(mujoco 4.0.1; load average {load}):\n\n" + table(results, floors) + "\n\nWall time: " + timing()
            + "\n")
    if args.out is not None:
        with atomic_path(args.out) as tmp:
            tmp.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
