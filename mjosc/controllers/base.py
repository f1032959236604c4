"""The controller interface shared by the classical laws, this paper's feedback and RL agents.

A controller sees exactly what an agent sees: the observation of
:class:`mjosc.envs.unicycle.UnicycleEnv` (goal-frame pose, Brockett coordinates,
phase) and the step's ``info`` (``time``, ``dt``, ``action_scale``).  It returns the
normalized action (v / v_max, w / w_max); the environment clips it to [-1, 1]
and reports saturation.
"""

from __future__ import annotations

import abc
import math

import numpy as np

from mjosc.errors import MjoscError


def goal_frame_pose(obs) -> np.ndarray:
    """(x, y, theta) in the goal frame from an observation; theta is the continuous x1."""
    obs = np.asarray(obs, dtype=float).reshape(-1)
    if obs.shape != (8,) or not np.all(np.isfinite(obs)):
        raise MjoscError(f"an mjosc observation has 8 finite entries, got shape {obs.shape}")
    return np.array([obs[0], obs[1], obs[4]])


def brockett_state(obs) -> np.ndarray:
    return np.asarray(obs, dtype=float).reshape(-1)[4:7].copy()


def chained_state(obs) -> np.ndarray:
    """Chained form z1' = u1, z2' = u2, z3' = z2 u1 of the unicycle (Murray and Sastry 1993).

    z1 = theta, z2 = x cos theta + y sin theta, z3 = x sin theta - y cos theta, with
    the same inputs as the Brockett form (u1 = w, u2 = v - z3 w); from the Brockett
    coordinates z3 = (x3 + x1 x2) / 2.
    """
    x1, x2, x3 = brockett_state(obs)
    return np.array([x1, x2, 0.5 * (x3 + x1 * x2)])


def normalize(v: float, w: float, info: dict) -> np.ndarray:
    """Physical (v, w) -> normalized action (v / v_max, w / w_max), using ``info["action_scale"]``.

    Not clipped: the environment clips to [-1, 1] and reports the step as saturated.
    """
    try:
        v_max, w_max = info["action_scale"]
    except (KeyError, TypeError, ValueError):
        raise MjoscError("info must carry 'action_scale' = (v_max, w_max); use an mjosc environment") from None
    return np.array([v / v_max, w / w_max], dtype=np.float32)


def info_time(info: dict) -> tuple[float, float]:
    try:
        t, dt = float(info["time"]), float(info["dt"])
    except (KeyError, TypeError, ValueError):
        raise MjoscError("info must carry 'time' and 'dt'; use an mjosc environment") from None
    if not (math.isfinite(t) and math.isfinite(dt) and dt > 0):
        raise MjoscError(f"info time {t!r} and dt {dt!r} must be finite with dt > 0")
    return t, dt


class Controller(abc.ABC):
    """``reset(obs, info)`` at the start of an episode, then ``act(obs, info) -> action``."""

    name = "controller"

    def reset(self, obs, info) -> None:
        """Forget the previous episode (default: nothing to forget)."""

    @abc.abstractmethod
    def act(self, obs, info) -> np.ndarray:
        """Normalized action (v / v_max, w / w_max) for the coming step (the env clips it)."""

    @property
    def params(self) -> dict:
        """The gains, for reports."""
        return {}
