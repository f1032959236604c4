"""Train the PPO baseline on an mjosc env and save the policy, its training curve and its seed.

    python scripts/train_ppo.py --steps 200000 --seed 0 --out docs [--policy-out PATH]
    python scripts/train_ppo.py --env mjosc/DiffDrive-v0 --preset realistic --steps 1000000 \
        --episode-steps 600 --max-minutes 13 --seed 0 --out docs --policy-out mjosc/controllers/ppo_diffdrive.zip

The default name is ppo_unicycle for mjosc/Unicycle-v0 and ppo_diffdrive for
mjosc/DiffDrive-v0.  ``--max-minutes`` stops training early at a wall-time budget
(the JSON then records the steps actually taken); ``--episode-steps`` sets the
training episodes' length on mjosc/DiffDrive-v0 (the env's ``episode_steps``).

    python scripts/train_ppo.py --env mjosc/RollingDisk-v0 --vector batch --envs 32 --name ppo_disk

``--vector sb3`` (the default) runs --envs single envs in Stable-Baselines3's
DummyVecEnv; ``--vector batch`` (RollingDisk-v0, DiffDrive-v0) steps them as one
``mujoco.batch.Batch`` (mjosc.envs.vector), adapted to SB3's VecEnv API.

writes (each atomically):
  ppo_unicycle.zip        the policy, into --out or to --policy-out (load with
                          stable_baselines3.PPO.load, or ``mjosc compare --controllers ppo
                          --ppo-policy ...``; mjosc ships its default as
                          mjosc/controllers/ppo_unicycle.zip)
and into --out:
  ppo_unicycle_curve.csv  one row per finished training episode: timesteps,
                          return, length, success (terminated: held within tolerance)
  ppo_unicycle_curve.png  return and success rate (moving average) against timesteps
  ppo_unicycle.json       seed, steps, wall time, hyper-parameters, versions

CPU only (torch is set to the requested number of threads).  Needs the extra:
pip install 'mjosc[rl]'.
"""

from __future__ import annotations

import argparse
import csv
import json
import platform
import sys
import time
from pathlib import Path

from mjosc._io import atomic_path


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=200_000, help="total environment steps (default 200000)")
    p.add_argument("--seed", type=int, default=0, help="seed of PPO, the environments and their starts (default 0)")
    p.add_argument("--envs", type=int, default=4, help="parallel environments in one process (default 4)")
    p.add_argument("--env", default="mjosc/Unicycle-v0", help="environment id (default mjosc/Unicycle-v0)")
    p.add_argument("--vector", choices=("sb3", "batch"), default="sb3",
                   help="sb3: SB3's DummyVecEnv of single envs (default); batch: the batched MuJoCo vector env")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    p.add_argument("--out", type=Path, default=Path("docs"), help="output directory (default docs)")
    p.add_argument("--preset", default=None, help="robot preset of a MuJoCo env (ideal or realistic)")
    p.add_argument("--episode-steps", type=int, default=None,
                   help="training episode length (mjosc/DiffDrive-v0's episode_steps; default the env's)")
    p.add_argument("--max-minutes", type=float, default=None, help="stop training after this wall time")
    p.add_argument("--name", default=None, help="file name stem (default ppo_unicycle or ppo_diffdrive)")
    p.add_argument("--policy-out", type=Path, default=None,
                   help="where the policy .zip goes (default OUT/NAME.zip; the shipped default policy is "
                        "mjosc/controllers/ppo_unicycle.zip)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    args = p.parse_args(argv)
    if args.steps <= 0 or args.envs <= 0 or args.threads <= 0:
        p.error("--steps, --envs and --threads must be positive")
    if args.max_minutes is not None and not args.max_minutes > 0:
        p.error("--max-minutes must be positive")
    if args.name is None:
        args.name = "ppo_" + args.env.split("/")[-1].split("-")[0].lower()
    if args.vector == "batch" and args.env not in ("mjosc/RollingDisk-v0", "mjosc/DiffDrive-v0"):
        p.error(f"--vector batch needs --env mjosc/RollingDisk-v0 or mjosc/DiffDrive-v0, not {args.env}")
    return args


def env_options(args) -> dict:
    options = {}
    if args.preset is not None:
        options["preset"] = args.preset
    if args.episode_steps is not None:
        options["episode_steps"] = args.episode_steps
    return options


def batched_vec_env(env_id: str, num_envs: int, seed: int, env_kwargs: dict | None = None):
    """The batched vector env behind SB3's VecEnv API (same-step autoreset, terminal_observation, VecMonitor)."""
    import gymnasium
    import numpy as np
    from gymnasium.vector import AutoresetMode
    from stable_baselines3.common.vec_env import VecEnv, VecMonitor

    class BatchedVecEnv(VecEnv):
        def __init__(self):
            # DISABLED: this adapter resets finished sub-envs itself, in the same step, as SB3 expects
            self.vector = gymnasium.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                                             autoreset_mode=AutoresetMode.DISABLED, **(env_kwargs or {}))
            self.template = self.vector.unwrapped.template
            super().__init__(num_envs, self.vector.single_observation_space, self.vector.single_action_space)

        def reset(self):
            obs, _ = self.vector.reset(seed=self._seeds[0])  # SB3's seeds are seed + index, as make_vec's
            self._reset_seeds()
            return obs

        def step_async(self, actions):
            self._actions = actions

        def step_wait(self):
            obs, reward, terminated, truncated, _ = self.vector.step(self._actions)
            done = terminated | truncated
            infos = [{"TimeLimit.truncated": bool(truncated[i] and not terminated[i])} for i in range(num_envs)]
            if done.any():
                for i in np.flatnonzero(done):
                    infos[i]["terminal_observation"] = obs[i].copy()
                fresh, _ = self.vector.reset(options={"reset_mask": done})
                obs = np.where(done[:, None], fresh, obs)
            return obs, reward.astype(np.float32), done, infos

        def close(self):
            self.vector.close()

        def get_attr(self, attr_name, indices=None):
            return [getattr(self.template, attr_name)] * len(self._get_indices(indices))

        def set_attr(self, attr_name, value, indices=None):
            raise AttributeError(f"cannot set {attr_name!r}: the batched env's sub-envs share one set of attributes; "
                                 "train with --vector sb3 to set them per sub-env")

        def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
            raise AttributeError(f"cannot call {method_name!r}: the batched env has no per-sub-env methods; "
                                 "train with --vector sb3 to call them")

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._get_indices(indices))

    venv = VecMonitor(BatchedVecEnv())
    venv.seed(seed)
    return venv


def _atomic(path: Path, write) -> None:
    """write(tmp_path) then rename onto path (mjosc._io.atomic_path); nothing half-written survives."""
    with atomic_path(path) as tmp:
        write(tmp)


def plot_curve(rows, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    steps = np.array([r["timesteps"] for r in rows], float)
    returns = np.array([r["return"] for r in rows], float)
    success = np.array([r["success"] for r in rows], float)
    window = max(1, min(100, len(rows) // 10))
    kernel = np.ones(window) / window
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax1.plot(steps, returns, ".", ms=2, alpha=0.3, color="tab:blue")
    if len(rows) >= window:
        ax1.plot(steps[window - 1:], np.convolve(returns, kernel, "valid"), color="tab:blue")
        ax2.plot(steps[window - 1:], np.convolve(success, kernel, "valid"), color="tab:green")
    # the first random episodes wander far off: scale the axis to the bulk of the curve
    ax1.set_ylim(np.percentile(returns, 2) * 1.1, max(0.0, float(returns.max())) + 1.0)
    ax1.set_ylabel("episode return")
    ax1.set_title(title, fontsize=9)
    ax2.set_ylabel(f"success rate ({window}-episode mean)")
    ax2.set_xlabel("environment steps")
    ax2.set_ylim(-0.02, 1.02)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        import stable_baselines3
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.callbacks import BaseCallback
        from stable_baselines3.common.env_util import make_vec_env
    except ImportError:
        print("train_ppo: error: needs Stable-Baselines3 and torch: pip install 'mjosc[rl]'", file=sys.stderr)
        return 2
    import gymnasium
    import numpy as np

    import mjosc  # noqa: F401 - registers the environments

    torch.set_num_threads(args.threads)
    env_id = args.env
    if args.vector == "batch":
        venv = batched_vec_env(env_id, args.envs, args.seed, env_options(args))
    else:
        venv = make_vec_env(env_id, n_envs=args.envs, seed=args.seed, env_kwargs=env_options(args))
    rows: list[dict] = []
    deadline = None if args.max_minutes is None else time.perf_counter() + 60.0 * args.max_minutes

    class Curve(BaseCallback):
        def _on_step(self) -> bool:
            if deadline is not None and time.perf_counter() > deadline:
                return False  # the wall-time budget is spent: stop here (the JSON says how far it got)
            for done, info in zip(self.locals["dones"], self.locals["infos"]):
                episode = info.get("episode")
                if done and episode is not None:
                    rows.append({
                        "timesteps": self.num_timesteps,
                        "return": float(episode["r"]),
                        "length": int(episode["l"]),
                        # SB3 marks a time-limit end; any other end is a hold in the tolerance ball
                        "success": int(not info.get("TimeLimit.truncated", False)),
                    })
            return True

    hyper = dict(n_steps=1024, batch_size=256, n_epochs=10, learning_rate=3e-4, gamma=0.99,
                 gae_lambda=0.95, clip_range=0.2, ent_coef=0.0, policy_kwargs=dict(net_arch=[64, 64]))
    model = PPO("MlpPolicy", venv, seed=args.seed, device="cpu", verbose=0, **hyper)
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps, callback=Curve(), progress_bar=False)
    wall = time.perf_counter() - start

    stem = args.out / args.name
    policy_path = args.policy_out if args.policy_out is not None else stem.with_suffix(".zip")
    _atomic(policy_path, lambda p: model.save(str(p)))

    def write_csv(p: Path):
        with open(p, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=["timesteps", "return", "length", "success"])
            w.writeheader()
            w.writerows(rows)

    _atomic(stem.parent / f"{args.name}_curve.csv", write_csv)
    preset = f" {args.preset}" if args.preset else ""
    title = f"PPO on {env_id}{preset}, seed {args.seed}, {model.num_timesteps} steps, {wall:.0f} s wall"
    _atomic(stem.parent / f"{args.name}_curve.png", lambda p: plot_curve(rows, p, title))
    meta = {
        "env": env_id,
        "env_options": env_options(args),
        "vector": args.vector,
        "seed": args.seed,
        "steps": args.steps,
        "steps_taken": model.num_timesteps,  # whole rollouts, or fewer when --max-minutes stopped it
        "max_minutes": args.max_minutes,
        "n_envs": args.envs,
        "torch_threads": args.threads,
        "wall_time_s": round(wall, 1),
        "episodes": len(rows),
        "final_success_rate_last100": float(np.mean([r["success"] for r in rows[-100:]])) if rows else 0.0,
        "hyperparameters": {k: v for k, v in hyper.items()},
        "command": "python scripts/train_ppo.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "versions": {"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
                     "gymnasium": gymnasium.__version__, "python": platform.python_version()},
    }
    _atomic(stem.parent / f"{args.name}.json", lambda p: p.write_text(json.dumps(meta, indent=2) + "\n"))
    if not args.quiet:
        print(json.dumps({k: meta[k] for k in ("seed", "steps", "wall_time_s", "episodes", "final_success_rate_last100")}))
        print(f"wrote {policy_path}, {args.name}_curve.csv/.png, {args.name}.json in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
