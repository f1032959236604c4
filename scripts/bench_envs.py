"""Steps per second of the mjosc environments against Gymnasium's CartPole-v1, in one process.

    python scripts/bench_envs.py [--steps 20000] [--repeat 5]

Every env is made with ``gymnasium.make`` (so the usual wrappers are included) and
stepped with pre-drawn uniform actions, resetting when an episode ends; each figure is
the median of ``--repeat`` timings (a MuJoCo env's steps and their bare physics replay
interleaved in blocks of ``--block`` steps: the machine may be shared).  Targets (issue 11):

- Unicycle-v0 at >= 1/4 of CartPole-v1's steps/s;
- RollingDisk-v0 and DiffDrive-v0: a whole env step <= 1.5x the time of its physics alone
  (the same physics replayed bare: each episode's start state and every step's actuator
  commands, ``mujoco.mj_step(model, data, nstep=frame_skip)`` on the env's own model; a robot
  at rest would be cheaper to simulate than one driven by the actions).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import gymnasium as gym
import numpy as np

import mjosc  # noqa: F401 - registers the ids


def _actions(env, steps: int) -> list:
    env.action_space.seed(0)
    return [env.action_space.sample() for _ in range(steps)]


def env_steps_per_second(env_id: str, steps: int, repeat: int, **kwargs) -> float:
    """Median env steps/s over ``repeat`` timings (no physics baseline: Unicycle-v0, CartPole-v1)."""
    env = gym.make(env_id, **kwargs)
    actions = _actions(env, steps)
    rates = []
    for _ in range(repeat):
        env.reset(seed=0)
        rates.append(steps / _run_env(env, actions))
    env.close()
    return statistics.median(rates)


def _run_env(env, actions):
    """Step ``env`` through ``actions`` (resetting at episode ends); the wall time."""
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return time.perf_counter() - start


def _run_env_traced(env, actions):
    """:func:`_run_env` of a MuJoCo env that also collects what its physics alone must replay: the start
    state and that of each episode after a reset with the index of its first step, and every step's
    actuator commands (a (steps, nu) array).  The commands are read from a view of ``data.ctrl`` bound
    once (the env keeps its MjData), so the recording costs the timed loop one row copy per step."""
    base = env.unwrapped
    ctrl = base.data.ctrl
    ctrls = np.empty((len(actions), base.model.nu))
    episodes = [(_state(base), 0)]
    start = time.perf_counter()
    for k, action in enumerate(actions):
        _, _, terminated, truncated, _ = env.step(action)
        ctrls[k] = ctrl
        if terminated or truncated:
            env.reset()
            episodes.append((_state(base), k + 1))
    return time.perf_counter() - start, (episodes, ctrls)


def _state(env) -> np.ndarray:
    import mujoco

    state = np.empty(mujoco.mj_stateSize(env.model, mujoco.mjtState.mjSTATE_INTEGRATION))
    mujoco.mj_getState(env.model, env.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    return state


def _physics_alone(env, data, trace) -> float:
    """The same physics as the env's run, on ``data`` (a second MjData of the env's model): each
    episode's start, its commands, frame_skip mj_steps each."""
    import mujoco

    model, skip = env.model, env.frame_skip
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    episodes, ctrls = trace
    ends = [first for _, first in episodes[1:]] + [len(ctrls)]
    start = time.perf_counter()
    for (state, first), end in zip(episodes, ends):
        mujoco.mj_setState(model, data, state, spec)
        for ctrl in ctrls[first:end]:
            data.ctrl[:] = ctrl
            mujoco.mj_step(model, data, nstep=skip)
    return time.perf_counter() - start


def mujoco_env_ratio(env_id: str, steps: int, repeat: int, block: int = 250, **kwargs) -> tuple[float, float, float]:
    """(env steps/s, physics-alone steps/s, median of the time ratios env / physics over ``repeat`` runs).

    Each run alternates ``block`` env steps with the bare replay of those steps, so that both see the
    same load of a shared machine (a block's replay starts from the state the env had before it)."""
    import mujoco

    env = gym.make(env_id, **kwargs)
    actions = _actions(env, steps)
    replay = mujoco.MjData(env.unwrapped.model)
    env_times, physics_times = [], []
    for _ in range(repeat):
        env.reset(seed=0)
        env_time = physics_time = 0.0
        for first in range(0, steps, block):
            elapsed, trace = _run_env_traced(env, actions[first:first + block])
            env_time += elapsed
            physics_time += _physics_alone(env.unwrapped, replay, trace)
            episodes, ctrls = trace
            if episodes[-1][1] < len(ctrls) and not np.array_equal(replay.qpos, env.unwrapped.data.qpos):
                raise RuntimeError(f"{env_id}: the bare replay left the env's trajectory; the ratio would be wrong")
        env_times.append(env_time)
        physics_times.append(physics_time)
    env.close()
    ratios = [e / p for e, p in zip(env_times, physics_times)]
    return steps / statistics.median(env_times), steps / statistics.median(physics_times), statistics.median(ratios)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help="env steps per timing (default 20000)")
    parser.add_argument("--repeat", type=int, default=5, help="timings per env, median kept (default 5)")
    parser.add_argument("--block", type=int, default=250,
                        help="MuJoCo env steps between two physics-alone replays (default 250)")
    args = parser.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; medians of {args.repeat}")

    cartpole = env_steps_per_second("CartPole-v1", args.steps, args.repeat)
    unicycle = env_steps_per_second("mjosc/Unicycle-v0", args.steps, args.repeat)
    print(f"{'env':<34} {'steps/s':>10}  target")
    print(f"{'CartPole-v1':<34} {cartpole:>10,.0f}")
    print(f"{'mjosc/Unicycle-v0':<34} {unicycle:>10,.0f}  {unicycle / cartpole:.2f} of CartPole (>= 0.25)")
    mujoco_steps = max(1000, args.steps // 4)
    print(f"\n{'env (preset)':<34} {'env steps/s':>11} {'physics only':>13} {'ratio':>6}  target <= 1.5")
    for env_id in ("mjosc/RollingDisk-v0", "mjosc/DiffDrive-v0"):
        for preset in ("ideal", "realistic"):
            full, bare, ratio = mujoco_env_ratio(env_id, mujoco_steps, args.repeat, args.block, preset=preset)
            print(f"{env_id + ' (' + preset + ')':<34} {full:>11,.0f} {bare:>13,.0f} {ratio:>6.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
