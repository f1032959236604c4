"""Benchmark: the batched closed-loop engine and the batched vector env against bare MuJoCo stepping.

Prints, in one run:

* N = 1, 16, 256 robots: :func:`mjosc.physics.run_closed_loops` (sensors -> Brockett ->
  gains -> commands for all N every control period, records, twin and metrics
  included) in robot-steps per second, against bare ``Batch.step`` of the same
  robots from the same starts with their first command held (no controller), one
  call per control period as the engine makes; target >= 80 % of bare at N = 256;
* one robot: :func:`mjosc.physics.run_closed_loop` with ``stepping="period"`` and
  ``"interval"`` against bare ``mj_step`` of the same robot from the same placed start, replaying
  the per-period run's own commands period by period (the same physics: targets <= 1.5x and
  <= 1.15x), and against its first command held for the whole run (a steady circle, cheaper to
  simulate than a steered robot, so a stricter baseline);
* memory per robot: the engine's Python/numpy peak (tracemalloc) at N = 256, plus the batch's state row;
* ``mjosc/RollingDisk-v0`` as a batched vector env (``vectorization_mode="vector_entry_point"``)
  at N = 32 with uniform random actions, against bare ``Batch`` stepping of the same model
  replaying the env's own commands (frame_skip physics steps per env step; target >= 80 %)
  and against ``vectorization_mode="sync"`` (must be faster).

The machine may be shared: every rate is the median of ``--repeat`` runs (3 x ``--repeat`` for
the single robot's short runs), the runs compared with each other interleaved, and every ratio
the median of the run-by-run (paired) ratios, which a load that drifts between rounds disturbs
less than a ratio of medians; the load average is printed.  The single robot's ratios are also
given on the thread's CPU clock (both sides run on one thread), the vector env's on the process's
(the batch's threads included): a load that preempts the process disturbs them less than the wall
clock, which also counts the batch's threads waiting for a CPU each time they are woken.

    python scripts/bench_batch.py [--robot disk] [--preset ideal] [--duration 5] [--repeat 3] [--nthread 0]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import tracemalloc

import mujoco
import numpy as np
from mujoco.batch import Batch

from mjosc.physics import closed_loop, make_robot, run_closed_loop, run_closed_loops
from mjosc.physics.stepping import advance_batch

START = (1.0, 1.0, 0.5)


def _starts(n: int) -> np.ndarray:
    """n starts on a ring around the goal (radius 1 to 1.4), headings spread."""
    angle = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    radius = 1.0 + 0.4 * (np.arange(n) % 3) / 2
    return np.stack([radius * np.cos(angle), radius * np.sin(angle), 0.5 - angle / 4], axis=1)


def _median_runs(runs: dict, repeat: int, clock=time.perf_counter) -> dict:
    """Time every function of ``runs`` ``repeat`` times, interleaved: {name: [seconds, ...]} (``clock``'s)."""
    times: dict = {name: [] for name in runs}
    for _ in range(repeat):
        for name, function in runs.items():
            t0 = clock()
            function()
            times[name].append(clock() - t0)
    return times


def _timed_both(runs: dict, repeat: int, cpu_clock=time.thread_time) -> tuple[dict, dict]:
    """:func:`_median_runs` on the wall clock and on a CPU clock (this thread's, or the process's
    with ``time.process_time``: all threads), from the same runs."""
    wall: dict = {name: [] for name in runs}
    cpu: dict = {name: [] for name in runs}
    for _ in range(repeat):
        for name, function in runs.items():
            w0, c0 = time.perf_counter(), cpu_clock()
            function()
            cpu[name].append(cpu_clock() - c0)
            wall[name].append(time.perf_counter() - w0)
    return wall, cpu


def _ratio(numerator: list, denominator: list) -> float:
    return statistics.median([a / b for a, b in zip(numerator, denominator)])


def _bare_batch(robot, starts, duration: float, eps: float, nthread: int):
    """Bare stepping of the engine's robots: placed as the engine places them, the first command held."""
    specs = [closed_loop._spec(robot, start=s, goal=(0.0, 0.0, 0.0), eps=eps, duration=duration, mode="sampled",
                               gamma=1.0, branch=None, record_hz=100.0, control_dt=None, tol_position=0.01,
                               tol_heading=0.02, model_params=None, stepping="period") for s in starts]
    batch, data = Batch(robot.model, len(starts), nthread=nthread), robot.make_data()
    state = np.empty(batch.nstate)
    for i, spec in enumerate(specs):
        closed_loop._place(robot, robot.model, data, spec)
        mujoco.mj_getState(robot.model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        batch.state[i] = state
    lengths = specs[0].plan.length.tolist()

    def run():
        batch.forward()
        for length in lengths:
            advance_batch(batch, length)

    return run, int(sum(lengths))


def batch_table(robot, args) -> None:
    print(f"{'N':>5s} {'bare Batch steps/s':>19s} {'engine steps/s':>15s} {'engine/bare (paired)':>21s}")
    for n in (1, 16, 256):
        starts = _starts(n)
        bare, steps = _bare_batch(robot, starts, args.duration, args.eps, args.nthread)
        times = _median_runs({"bare": bare, "engine": lambda: run_closed_loops(
            robot, starts=starts, eps=args.eps, duration=args.duration, nthread=args.nthread)}, args.repeat)
        print(f"{n:5d} {n * steps / statistics.median(times['bare']):19.0f} "
              f"{n * steps / statistics.median(times['engine']):15.0f} "
              f"{1 / _ratio(times['engine'], times['bare']):20.0%}", flush=True)


def _loop_commands(robot, args) -> list:
    """(ctrl, nstep) of every control period of one per-period run, captured outside the timings."""
    from mjosc.physics import engine

    periods, real = [], engine.advance

    def capture(model, data, nstep):
        periods.append((data.ctrl.copy(), nstep))
        real(model, data, nstep)

    engine.advance = capture
    try:
        run_closed_loop(robot, start=START, eps=args.eps, duration=args.duration, limits="clip")
    finally:
        engine.advance = real
    return periods


def single_table(robot, args) -> None:
    """The loop against bare mj_step: of the same steps and commands (the loop's own, replayed), and
    with its first command held (a robot on a steady circle: cheaper physics than a steered one)."""
    m, d = robot.model, robot.make_data()
    steps = int(round(args.duration / robot.timestep))
    periods = _loop_commands(robot, args)
    spec = closed_loop._spec(robot, start=START, goal=(0.0, 0.0, 0.0), eps=args.eps, duration=args.duration,
                             mode="sampled", gamma=1.0, branch=None, record_hz=100.0, control_dt=None,
                             tol_position=0.01, tol_heading=0.02, model_params=None, stepping="period")

    def replay():
        closed_loop._place(robot, m, d, spec)
        for ctrl, nstep in periods:
            d.ctrl[:] = ctrl
            mujoco.mj_step(m, d, nstep=nstep)

    def held():
        closed_loop._place(robot, m, d, spec)
        mujoco.mj_step(m, d, nstep=steps)

    runs = {"replay": replay, "held": held}
    for stepping in ("period", "interval"):
        # eq. S1 on every preset (limits "clip", as the batch runs; the realistic presets' default is the
        # limit-aware design, which stepping interval refuses)
        runs[stepping] = lambda stepping=stepping: run_closed_loop(robot, start=START, eps=args.eps,
                                                                   duration=args.duration, stepping=stepping,
                                                                   limits="clip")
    # one run lasts a fraction of a second: 3 pairs per --repeat, so that a load spike moves the median less
    times, cpu = _timed_both(runs, 3 * args.repeat)
    print(f"one robot, {steps} steps, bare mj_step {steps / statistics.median(times['replay']):.0f} steps/s "
          f"replaying the loop's commands ({steps / statistics.median(times['held']):.0f} with the first held), "
          f"median of {3 * args.repeat} paired runs:")
    for stepping, target in (("period", 1.5), ("interval", 1.15)):
        print(f"  run_closed_loop stepping={stepping}: {_ratio(times[stepping], times['replay']):.2f}x bare "
              f"(<= {target}; CPU time {_ratio(cpu[stepping], cpu['replay']):.2f}x), "
              f"{_ratio(times[stepping], times['held']):.2f}x bare with the first command held", flush=True)


def memory(robot, args, n: int = 256) -> None:
    tracemalloc.start()
    run_closed_loops(robot, starts=_starts(n), eps=args.eps, duration=args.duration, nthread=args.nthread)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    state_row = mujoco.mj_stateSize(robot.model, mujoco.mjtState.mjSTATE_INTEGRATION) * 8
    print(f"memory per robot (N = {n}, {args.duration:g} s): {peak / n / 1024:.0f} KiB engine peak "
          f"(logs, records, metrics) + {state_row} B batch state row", flush=True)


def vector_env_table(args, n: int = 32, steps: int = 300) -> None:
    """The batched vector env against bare Batch replaying its commands, and against the sync vector env."""
    import gymnasium as gym

    import mjosc  # noqa: F401 - registers the ids

    env_id = "mjosc/RollingDisk-v0"
    vector = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", nthread=args.nthread)
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync")
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (steps, n, 2)).astype(np.float32)
    inner = vector.unwrapped
    bare, start_states, commands = Batch(inner.model, n, nthread=args.nthread), np.empty((n, inner.batch.nstate)), []

    def capture():  # the env's commands, once, outside the timings (the runs are deterministic)
        vector.reset(seed=0)
        start_states[:] = inner.batch.state
        for action in actions:
            vector.step(action)
            commands.append(inner.batch.bind("ctrl").copy())

    def run_vector():
        vector.reset(seed=0)
        for action in actions:
            vector.step(action)

    def run_bare():
        bare.state[:] = start_states
        bare.forward()
        ctrl = bare.bind("ctrl")
        for command in commands:
            ctrl[:] = command
            advance_batch(bare, inner.template.frame_skip)

    def run_sync():
        sync.reset(seed=0)
        for action in actions:
            sync.step(action)

    capture()
    # CPU: the process's time, the batch's threads included (the work, without the waits for a CPU)
    times, cpu = _timed_both({"vector": run_vector, "bare": run_bare, "sync": run_sync}, args.repeat,
                             cpu_clock=time.process_time)
    rate = {name: n * steps / statistics.median(t) for name, t in times.items()}
    print(f"{env_id} x {n} ({inner.template.frame_skip} physics steps per env step), env steps/s: "
          f"batched {rate['vector']:.0f}, bare Batch {rate['bare']:.0f} "
          f"({1 / _ratio(times['vector'], times['bare']):.0%} of bare paired, >= 80 %; "
          f"CPU time {1 / _ratio(cpu['vector'], cpu['bare']):.0%}), "
          f"sync {rate['sync']:.0f} (batched {_ratio(times['sync'], times['vector']):.1f}x faster)", flush=True)
    vector.close()
    sync.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="disk", help="robot name (default disk)")
    parser.add_argument("--preset", default="ideal", help="preset (default ideal)")
    parser.add_argument("--duration", type=float, default=5.0, help="simulated seconds per run (default 5)")
    parser.add_argument("--eps", type=float, default=0.5, help="sampling interval (default 0.5)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per figure, median taken (default 3)")
    parser.add_argument("--nthread", type=int, default=0, help="batch threads (default 0: all CPUs)")
    args = parser.parse_args()
    robot = make_robot(args.robot, preset=args.preset)
    load = os.getloadavg()
    print(f"{args.robot} ({args.preset}), eps {args.eps:g}, {args.duration:g} s simulated, median of {args.repeat}; "
          f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} CPUs")
    batch_table(robot, args)
    single_table(robot, args)
    memory(robot, args)
    vector_env_table(args)


if __name__ == "__main__":
    main()
