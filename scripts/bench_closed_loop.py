"""Benchmark: the whole closed loop (sensors, control, mj_step) against bare mj_step.

For each robot and preset, times

* bare:   ``mujoco.mj_step(m, d, nstep=N)`` on the same model (the floor),
* loop:   :func:`mjosc.physics.run_closed_loop` over the same number of steps
          (sensors -> pose -> Brockett -> gains -> u(t) -> (v, w) -> ctrl -> mj_step,
          recording, the kinematic twin and the metrics included),

and prints steps per second and the overhead ratio loop/bare (target <= 1.5 in
sampled mode).  Each figure is the best of ``--repeat`` runs.

    python scripts/bench_closed_loop.py [--duration 20] [--repeat 3] [--classical]
"""

from __future__ import annotations

import argparse
import time

import mujoco

from mjosc.physics import run_closed_loop
from mjosc.robots import make_robot


def best_of(repeat, func):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run (default 20)")
    parser.add_argument("--eps", type=float, default=0.5, help="sampling interval (default 0.5)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per figure, best taken (default 3)")
    parser.add_argument("--classical", action="store_true", help="also time classical mode")
    args = parser.parse_args()
    modes = ["sampled"] + (["classical"] if args.classical else [])
    print(f"start (1, 1, 0.5), eps {args.eps:g}, {args.duration:g} s simulated, best of {args.repeat}")
    print(f"{'robot':10s} {'preset':10s} {'mode':10s} {'steps':>7s} {'bare steps/s':>13s} {'loop steps/s':>13s} {'ratio':>6s}")
    for name in ("disk", "diffdrive"):
        for preset in ("ideal", "realistic"):
            robot = make_robot(name, preset=preset)
            m = robot.model
            steps = int(round(args.duration / robot.timestep))
            d = mujoco.MjData(m)

            def bare():
                mujoco.mj_resetData(m, d)
                robot.set_pose(d, (1.0, 1.0, 0.5))
                mujoco.mj_step(m, d, nstep=steps)

            t_bare = best_of(args.repeat, bare)
            for mode in modes:
                def loop():
                    run_closed_loop(robot, start=(1.0, 1.0, 0.5), eps=args.eps, duration=args.duration, mode=mode)

                t_loop = best_of(args.repeat, loop)
                print(f"{name:10s} {preset:10s} {mode:10s} {steps:7d} {steps / t_bare:13.0f} {steps / t_loop:13.0f} "
                      f"{t_loop / t_bare:6.2f}", flush=True)


if __name__ == "__main__":
    main()
