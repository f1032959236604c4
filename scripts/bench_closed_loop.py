"""Benchmark: the whole closed loop (sensors, control, mj_step) against bare mj_step.

For each robot and preset, times

* bare:   ``mujoco.mj_step(m, d, nstep=N)`` on the same model (the floor), with
          the robot rolling under a constant command (v, w) = (1, 1) (clipped to
          the preset's limits): a robot at rest makes MuJoCo's contact solve
          cheaper than any moving run, so that figure is printed too ("vs rest"),
* loop:   :func:`mjosc.physics.closed_loop.run_closed_loop` over the same number of steps
          (sensors -> pose -> Brockett -> gains -> u(t) -> (v, w) -> ctrl -> mj_step,
          recording, the kinematic twin and the metrics included),

and prints steps per second and the overhead ratio loop/bare rolling (target
<= 1.5 in sampled mode).  Each figure is the best of ``--repeat`` runs, bare and
loop runs interleaved so that a shared machine's load hits both alike.

``--limit-aware`` times the limit-aware loop on the realistic diff drive from
(1, 1, 0.5) for 40 s (``mjosc run --robot diffdrive --preset realistic --start
1,1,0.5 --duration 40``): the plan at the first command and the basis tables
filled with it (once per process, ``ParkingController._fill_tables``), the
per-interval prediction (each interval's time-scaled design from the measured
pose, ``limited_interval``) as a share of the closed loop's time (target <= 5 %;
the median over the runs is printed with the load average), and the twin's
prediction after the run.

    python scripts/bench_closed_loop.py [--duration 20] [--repeat 5] [--classical] [--limit-aware]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import mujoco

from mjosc.physics.closed_loop import run_closed_loop
from mjosc.physics.robots import make_robot
from mjosc.unicycle import parking


def _timed_calls(module, name, spent: list):
    """Replace module.name by a wrapper appending each call's seconds to ``spent``; returns the original."""
    original = getattr(module, name)

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            spent.append(time.perf_counter() - t0)

    setattr(module, name, timed)
    return original


def limit_aware(repeat: int) -> None:
    """The limit-aware loop's time split: plan, per-interval prediction, twin, the rest of the loop."""
    print("limit-aware loop: diffdrive realistic, start (1, 1, 0.5), 40 s simulated (default plan); "
          f"load average {os.getloadavg()[0]:.2f}")
    shares = []
    for _ in range(repeat):
        plans, tables, intervals = [], [], []
        plan_original = _timed_calls(parking, "plan_parking", plans)
        tables_original = _timed_calls(parking.ParkingController, "_fill_tables", tables)
        interval_original = _timed_calls(parking, "limited_interval", intervals)
        try:
            t0 = time.perf_counter()
            run = run_closed_loop("diffdrive", preset="realistic", start=(1.0, 1.0, 0.5), duration=40.0)
            total = time.perf_counter() - t0
        finally:
            parking.plan_parking, parking.limited_interval = plan_original, interval_original
            parking.ParkingController._fill_tables = tables_original
        started = len(run.metrics["interval_lengths"])
        in_loop, twin = sum(intervals[:started]), sum(intervals[started:])
        loop = total - plans[0] - tables[0] - twin
        shares.append(100 * in_loop / loop)
        print(f"  total {total:6.2f} s: plan {plans[0]:6.2f} s, basis tables {1e3 * tables[0]:4.1f} ms; closed loop "
              f"{loop:5.2f} s, of which per-interval prediction {1e3 * in_loop:6.1f} ms ({started} intervals, "
              f"{1e3 * in_loop / started:.2f} ms each, {shares[-1]:4.1f} %); twin prediction {1e3 * twin:5.1f} ms", flush=True)
    print(f"  per-interval prediction: median {statistics.median(shares):.1f} % of the closed loop "
          f"(target <= 5 %), range {min(shares):.1f}-{max(shares):.1f} %; load average {os.getloadavg()[0]:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run (default 20)")
    parser.add_argument("--eps", type=float, default=0.5, help="sampling interval (default 0.5)")
    parser.add_argument("--repeat", type=int, default=5, help="runs per figure, best taken (default 5)")
    parser.add_argument("--classical", action="store_true", help="also time classical mode")
    parser.add_argument("--limit-aware", action="store_true", help="only time the limit-aware loop")
    args = parser.parse_args()
    if args.limit_aware:
        limit_aware(args.repeat)
        return
    modes = ["sampled"] + (["classical"] if args.classical else [])
    print(f"start (1, 1, 0.5), eps {args.eps:g}, {args.duration:g} s simulated, best of {args.repeat} "
          f"(bare and loop runs interleaved)")
    print(f"{'robot':10s} {'preset':10s} {'mode':10s} {'steps':>7s} {'bare rest/s':>12s} {'bare rolling/s':>15s} "
          f"{'loop steps/s':>13s} {'ratio':>6s} {'vs rest':>8s}")
    for name in ("disk", "diffdrive"):
        for preset in ("ideal", "realistic"):
            robot = make_robot(name, preset=preset)
            m = robot.model
            steps = int(round(args.duration / robot.timestep))
            d = mujoco.MjData(m)
            v, w, _ = robot.clip_command(1.0, 1.0)

            def bare(v=0.0, w=0.0):
                mujoco.mj_resetData(m, d)
                robot.set_pose(d, (1.0, 1.0, 0.5), v=float(v), w=float(w))
                t0 = time.perf_counter()
                mujoco.mj_step(m, d, nstep=steps)
                return time.perf_counter() - t0

            for mode in modes:
                def loop():
                    t0 = time.perf_counter()
                    # eq. S1 on every preset (limits "clip"): the loop this table has always timed; the
                    # limit-aware design has its own table (--limit-aware)
                    run_closed_loop(robot, start=(1.0, 1.0, 0.5), eps=args.eps, duration=args.duration, mode=mode,
                                    limits="clip")
                    return time.perf_counter() - t0

                rest = rolling = looped = float("inf")
                for _ in range(args.repeat):
                    rest = min(rest, bare())
                    rolling = min(rolling, bare(v, w))
                    looped = min(looped, loop())
                print(f"{name:10s} {preset:10s} {mode:10s} {steps:7d} {steps / rest:12.0f} {steps / rolling:15.0f} "
                      f"{steps / looped:13.0f} {looped / rolling:6.2f} {looped / rest:8.2f}", flush=True)


if __name__ == "__main__":
    main()
