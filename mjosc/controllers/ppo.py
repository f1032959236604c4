"""A Stable-Baselines3 PPO agent as a controller (optional extra ``mjosc[rl]``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjosc.controllers.base import Controller
from mjosc.errors import MjoscError

#: The policy trained on ``mjosc/Unicycle-v0`` by ``scripts/train_ppo.py``, shipped as package
#: data beside this module, so it loads from any working directory.
DEFAULT_POLICY = Path(__file__).resolve().with_name("ppo_unicycle.zip")
#: The policy trained on ``mjosc/DiffDrive-v0`` realistic (``scripts/train_ppo.py --env ... --preset realistic``):
#: chosen by default on an env with drive limits (``info["drive_limits"]``).
DIFFDRIVE_POLICY = Path(__file__).resolve().with_name("ppo_diffdrive.zip")


def require_rl():
    """Import Stable-Baselines3 or say how to install it."""
    try:
        import stable_baselines3
    except ImportError:
        raise MjoscError(
            "the ppo controller needs Stable-Baselines3 and CPU torch: pip install 'mjosc[rl]'"
        ) from None
    return stable_baselines3


def _existing(path: Path) -> Path:
    if not path.is_file():
        raise MjoscError(
            f"PPO policy {str(path)!r} not found; train one with scripts/train_ppo.py "
            "or pass the saved .zip (--ppo-policy PATH)"
        )
    return path


def _load(path: Path):
    model = require_rl().PPO.load(str(path), device="cpu")
    if getattr(model.policy, "squash_output", False):
        raise MjoscError(f"PPO policy {str(path)!r} squashes its actions; mjosc expects a Gaussian MlpPolicy")
    return model


def torch_no_grad():
    import torch

    return torch.no_grad()


class PPOController(Controller):
    """A saved PPO policy (Schulman et al. 2017, "Proximal Policy Optimization Algorithms",
    as implemented by Stable-Baselines3), acting deterministically (the mean action).

    ``policy``: path of the ``.zip`` that ``PPO.save`` wrote (default: the policy
    shipped with mjosc, ``mjosc/controllers/ppo_unicycle.zip``, made by
    ``scripts/train_ppo.py``; a relative path is taken from the working directory).  The policy
    sees the same observation and returns the same normalized action as any
    controller, so it runs on every mjosc environment.  Without ``policy`` the
    controller picks the shipped policy matching the env at ``reset``:
    ``ppo_diffdrive.zip`` (trained on ``mjosc/DiffDrive-v0`` realistic, within its
    limits) where ``info["drive_limits"]`` is set, else ``ppo_unicycle.zip``
    (trained on ``mjosc/Unicycle-v0``'s action scale).
    """

    name = "ppo"

    def __init__(self, *, policy: str | Path | None = None):
        self._explicit = policy is not None
        self._models: dict = {}  # the policies loaded, by path: each loaded once, when first used
        self.path = _existing(Path(policy).resolve() if policy is not None else DEFAULT_POLICY)
        require_rl()  # a missing extra is reported here, not at the first reset
        if self._explicit:
            self.model  # noqa: B018 - a given policy is loaded (and checked) now; the shipped ones at reset

    @property
    def model(self):
        """The Stable-Baselines3 model of ``self.path`` (loaded on first use)."""
        model = self._models.get(self.path)
        if model is None:
            model = self._models[self.path] = _load(self.path)
        return model

    def reset(self, obs, info) -> None:
        if not self._explicit:  # the shipped policy that matches the env
            self.path = _existing(DIFFDRIVE_POLICY if info.get("drive_limits") else DEFAULT_POLICY)

    def act(self, obs, info):
        # SB3 clips the Gaussian mean to the Box only when it steps an env itself; here the
        # env clips it, so a mean beyond +/-1 is counted as saturation like any controller's
        model = self.model
        obs_tensor, _ = model.policy.obs_to_tensor(np.asarray(obs, dtype=np.float32))
        with torch_no_grad():
            mean = model.policy.get_distribution(obs_tensor).distribution.mean
        return mean.cpu().numpy().reshape(2).astype(np.float32)

    @property
    def params(self) -> dict:
        # a shipped policy is named by its package path, so results do not carry this machine's paths
        shipped = self.path.parent == DEFAULT_POLICY.parent
        return {"policy": f"mjosc/controllers/{self.path.name}" if shipped else str(self.path)}
