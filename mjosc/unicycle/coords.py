"""Unicycle pose <-> Brockett coordinates: the exact map (docs/architecture.md, "Unicycle and Brockett").

A unicycle pose ``(x, y, th)`` with ``x' = v cos th, y' = v sin th, th' = w``,
expressed in the goal frame, becomes the Brockett integrator state

    x1 = th
    x2 = x cos th + y sin th
    x3 = 2 (x sin th - y cos th) - th (x cos th + y sin th)

with inputs ``u1 = w``, ``u2 = v - (x sin th - y cos th) w``, so that
``x1' = u1, x2' = u2, x3' = u1 x2 - u2 x1`` holds exactly.  The map is a global
diffeomorphism for a continuous (unwrapped) heading: ``th`` must not jump by
2 pi during a run, which is what :class:`HeadingUnwrapper` is for.

All functions are vectorized over leading axes (the last axis holds the
pose / state components) and accept anything ``numpy.asarray`` accepts.
"""

from __future__ import annotations

import math

import numpy as np

from mjosc.checks import poses
from mjosc.errors import MjoscError

__all__ = [
    "wrap_angle",
    "to_goal_frame",
    "goal_frame_components",
    "brockett_components",
    "from_goal_frame",
    "pose_to_brockett",
    "brockett_to_pose",
    "to_goal_frame_unchecked",
    "from_goal_frame_unchecked",
    "pose_to_brockett_unchecked",
    "brockett_to_pose_unchecked",
    "brockett_position_gaps",
    "unicycle_to_brockett_input",
    "brockett_to_unicycle_input",
    "GOAL_FRAME",
    "HeadingUnwrapper",
    "yaw_from_quaternion",
    "continue_heading",
    "continue_headings",
    "rotate_to_goal",
    "along_across",
    "goal_frame_parts",
]

_PI = math.pi
#: The goal frame's origin as a goal pose, for the unchecked functions on goal-frame poses.
GOAL_FRAME = np.zeros(3)
GOAL_FRAME.flags.writeable = False
_TWO_PI = 2.0 * math.pi


# -- Unchecked kernels --------------------------------------------------------
# They use only arithmetic and the functions passed in, so the same code serves
# one robot (Python floats with math.sin ...: a hot loop's speed) and N robots
# (arrays with numpy.sin ...).


def yaw_from_quaternion(qw, qx, qy, qz, atan2=np.arctan2):
    """Heading (rotation about z) of a unit quaternion (w, x, y, z), in (-pi, pi]."""
    return atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def continue_heading(previous, heading):
    """heading + 2 pi n closest to previous: one step of :class:`HeadingUnwrapper`.

    ``%`` is the floor modulo for floats and for arrays alike, so this is
    :func:`wrap_angle` of the difference, added to ``previous``.
    """
    return previous + _wrapped(heading - previous)


def continue_headings(previous, headings):
    """:func:`continue_heading` along a sequence of headings (T,), vectorized: the continuous headings (T,)."""
    changes = _wrapped(np.diff(np.concatenate([[previous], headings])))
    return previous + np.cumsum(changes)


def _wrapped(angle):
    return _PI - (_PI - angle) % _TWO_PI


def rotate_to_goal(dx, dy, cos_goal, sin_goal):
    """A world displacement (dx, dy) from the goal -> its (x, y) in the goal frame."""
    return cos_goal * dx + sin_goal * dy, cos_goal * dy - sin_goal * dx


def along_across(x, y, th, sin=np.sin, cos=np.cos):
    """Goal-frame position -> (along, across) the heading th: x2 and the part of x3 of the Brockett map."""
    c, s = cos(th), sin(th)
    return x * c + y * s, x * s - y * c


def goal_frame_parts(px, py, heading, goal_x, goal_y, cos_goal, sin_goal, sin=np.sin, cos=np.cos):
    """World position and goal-frame heading -> (along, across) of the Brockett map, the goal's
    cosine and sine given (a loop computes them once)."""
    xg, yg = rotate_to_goal(px - goal_x, py - goal_y, cos_goal, sin_goal)
    return along_across(xg, yg, heading, sin, cos)


def wrap_angle(angle):
    """Wrap angles into (-pi, pi]."""
    a = np.asarray(angle, dtype=float)
    wrapped = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    return wrapped if wrapped.ndim else float(wrapped)


def goal_frame_components(x, y, th, goal_x, goal_y, goal_th):
    """Unchecked core of :func:`to_goal_frame` on components (floats or arrays): (x, y, th) in the goal frame.

    For hot loops whose input was checked once; the public functions check and stack.
    """
    x_goal, y_goal = rotate_to_goal(x - goal_x, y - goal_y, np.cos(goal_th), np.sin(goal_th))
    return x_goal, y_goal, th - goal_th


def brockett_components(x, y, th):
    """Unchecked core of :func:`pose_to_brockett` on goal-frame components: (x1, x2, x3)."""
    along, across = along_across(x, y, th)
    return th, along, 2.0 * across - th * along


def to_goal_frame_unchecked(pose, goal) -> np.ndarray:
    """:func:`to_goal_frame` of float arrays (..., 3) already checked: for loops whose input was checked once."""
    return np.stack(goal_frame_components(pose[..., 0], pose[..., 1], pose[..., 2],
                                          goal[..., 0], goal[..., 1], goal[..., 2]), axis=-1)


def from_goal_frame_unchecked(pose_in_goal_frame, goal) -> np.ndarray:
    """:func:`from_goal_frame` of float arrays (..., 3) already checked."""
    p, g = pose_in_goal_frame, goal
    c, s = np.cos(g[..., 2]), np.sin(g[..., 2])
    return np.stack(
        [g[..., 0] + c * p[..., 0] - s * p[..., 1], g[..., 1] + s * p[..., 0] + c * p[..., 1], p[..., 2] + g[..., 2]],
        axis=-1,
    )


def pose_to_brockett_unchecked(pose, goal) -> np.ndarray:
    """:func:`pose_to_brockett` of float arrays (..., 3) already checked."""
    q = to_goal_frame_unchecked(pose, goal)
    return np.stack(brockett_components(q[..., 0], q[..., 1], q[..., 2]), axis=-1)


def brockett_to_pose_unchecked(x, goal) -> np.ndarray:
    """:func:`brockett_to_pose` of float arrays (..., 3) already checked."""
    th, along = x[..., 0], x[..., 1]
    across = 0.5 * (x[..., 2] + th * along)
    c, s = np.cos(th), np.sin(th)
    return from_goal_frame_unchecked(np.stack([along * c + across * s, along * s - across * c, th], axis=-1), goal)


def brockett_position_gaps(predicted, measured) -> np.ndarray:
    """Distance (m) between the positions of two arrays (K, 3) of Brockett states (checked), e.g. a
    prediction and a measurement: the same in every goal frame."""
    gap = brockett_to_pose_unchecked(predicted, GOAL_FRAME) - brockett_to_pose_unchecked(measured, GOAL_FRAME)
    return np.hypot(gap[:, 0], gap[:, 1])


def to_goal_frame(pose, goal=(0.0, 0.0, 0.0)) -> np.ndarray:
    """World pose -> pose in the goal frame (heading difference not wrapped)."""
    return to_goal_frame_unchecked(poses(pose, "pose"), poses(goal, "goal"))


def from_goal_frame(pose_in_goal_frame, goal=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Pose in the goal frame -> world pose (inverse of :func:`to_goal_frame`)."""
    return from_goal_frame_unchecked(poses(pose_in_goal_frame, "pose_in_goal_frame"), poses(goal, "goal"))


def pose_to_brockett(pose, goal=(0.0, 0.0, 0.0)) -> np.ndarray:
    """World pose (heading continuous) -> Brockett state relative to ``goal``."""
    return pose_to_brockett_unchecked(poses(pose, "pose"), poses(goal, "goal"))


def brockett_to_pose(x, goal=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Brockett state -> world pose (exact inverse of :func:`pose_to_brockett`)."""
    return brockett_to_pose_unchecked(poses(x, "Brockett state"), poses(goal, "goal"))


def unicycle_to_brockett_input(pose_in_goal_frame, v, w):
    """(v, w) at a goal-frame pose -> Brockett inputs (u1, u2)."""
    q = poses(pose_in_goal_frame, "pose_in_goal_frame")
    v = np.asarray(v, dtype=float)
    w = np.asarray(w, dtype=float)
    across = q[..., 0] * np.sin(q[..., 2]) - q[..., 1] * np.cos(q[..., 2])
    return w + 0.0 * across, v - across * w


def brockett_to_unicycle_input(pose_in_goal_frame, u1, u2):
    """Brockett inputs (u1, u2) at a goal-frame pose -> (v, w)."""
    q = poses(pose_in_goal_frame, "pose_in_goal_frame")
    u1 = np.asarray(u1, dtype=float)
    u2 = np.asarray(u2, dtype=float)
    across = q[..., 0] * np.sin(q[..., 2]) - q[..., 1] * np.cos(q[..., 2])
    return u2 + across * u1, u1 + 0.0 * across


class HeadingUnwrapper:
    """Turn a wrapped heading stream (e.g. a quaternion's yaw) into a continuous one.

    The first heading is wrapped into (-pi, pi] relative to ``reference`` (the
    goal heading), once; every later reading is moved by the multiple of 2 pi
    that makes it closest to the previous continuous value.  Readings must be
    taken often enough that the true heading changes by less than pi between
    them (at 2 kHz this allows 6000 rad/s).
    """

    def __init__(self, reference: float = 0.0):
        reference = float(reference)
        if not math.isfinite(reference):
            raise MjoscError(f"reference heading must be finite, got {reference!r}")
        self.reference = reference
        self.value: float | None = None

    def reset(self) -> None:
        self.value = None

    def __call__(self, heading: float) -> float:
        heading = float(heading)
        if not math.isfinite(heading):
            raise MjoscError(f"heading reading must be finite, got {heading!r}")
        self.value = continue_heading(self.reference if self.value is None else self.value, heading)
        return self.value
