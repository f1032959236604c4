"""A Stable-Baselines3 PPO agent as a controller (optional extra ``mjosc[rl]``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjosc.controllers.base import Controller
from mjosc.errors import MjoscError

#: Where ``scripts/train_ppo.py`` saves the policy trained on ``mjosc/Unicycle-v0``.
DEFAULT_POLICY = Path("docs") / "ppo_unicycle.zip"


def require_rl():
    """Import Stable-Baselines3 or say how to install it."""
    try:
        import stable_baselines3
    except ImportError:
        raise MjoscError(
            "the ppo controller needs Stable-Baselines3 and CPU torch: pip install 'mjosc[rl]'"
        ) from None
    return stable_baselines3


class PPOController(Controller):
    """A saved PPO policy (Schulman et al. 2017, "Proximal Policy Optimization Algorithms",
    as implemented by Stable-Baselines3), acting deterministically (the mean action).

    ``policy``: path of the ``.zip`` that ``PPO.save`` wrote (default
    ``docs/ppo_unicycle.zip``, made by ``scripts/train_ppo.py``).  The policy
    sees the same observation and returns the same normalized action as any
    controller, so it runs on every mjosc environment; it was trained on
    ``mjosc/Unicycle-v0``'s action scale.
    """

    name = "ppo"

    def __init__(self, *, policy: str | Path | None = None):
        path = Path(policy) if policy is not None else DEFAULT_POLICY
        if not path.is_file():
            raise MjoscError(
                f"PPO policy {str(path)!r} not found; train one with scripts/train_ppo.py "
                "or pass the saved .zip (--ppo-policy PATH)"
            )
        sb3 = require_rl()
        self.path = path
        self.model = sb3.PPO.load(str(path), device="cpu")

    def act(self, obs, info):
        action, _ = self.model.predict(np.asarray(obs, dtype=np.float32), deterministic=True)
        return np.clip(np.asarray(action, dtype=np.float32).reshape(2), -1.0, 1.0)

    @property
    def params(self) -> dict:
        return {"policy": str(self.path)}
