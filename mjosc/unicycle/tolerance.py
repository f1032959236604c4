"""When a pose counts as "at the goal": one definition for ``mjosc run``, ``mjosc compare`` and sweeps.

A goal-frame pose (x, y, theta) has two errors, each in its own unit:

    position error = sqrt(x^2 + y^2)          (m)
    heading error  = abs(wrap(theta))         (rad, theta wrapped into (-pi, pi])

It is *within tolerance* when position error <= tol_position **and** heading
error <= tol_heading, each checked on its own (metres and radians are never
added).  Over a sampled trace t_0 < t_1 < ... < t_N:

- ``time_reached``: the first t_k within tolerance (first entry; it may leave again);
- ``time_to_tolerance``: the first t_k after which every sample stays within
  tolerance until t_N (NaN when the last sample is outside);
- ``success``: the trace ends within tolerance and has stayed there for at
  least ``hold_time``: t_N - time_to_tolerance >= hold_time.

Pure numpy; :func:`tolerance_outcome` checks its input once, the helpers below
it do not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjosc.checks import nonnegative_number, positive_number
from mjosc.errors import MjoscError
from mjosc.unicycle.coords import to_goal_frame_unchecked

__all__ = [
    "pose_time_to_tolerance",
    "pose_errors",
    "position_heading_errors",
    "within_tolerance",
    "time_reached",
    "time_to_tolerance",
    "ToleranceOutcome",
    "tolerance_outcome",
]

#: Slack on the hold-time comparison: t_N - t_k is a difference of step times (k dt rounding).
_HOLD_SLACK = 1e-9


def pose_errors(pose_goal) -> tuple:
    """(position error in m, heading error in rad) of goal-frame poses; vectorized over leading axes."""
    q = np.asarray(pose_goal, dtype=float)
    heading = np.abs(np.pi - np.mod(np.pi - q[..., 2], 2.0 * np.pi))
    position = np.hypot(q[..., 0], q[..., 1])
    if position.ndim == 0:
        return float(position), float(heading)
    return position, heading


def position_heading_errors(x: float, y: float, theta: float) -> tuple[float, float]:
    """Unchecked scalar :func:`pose_errors` for hot loops (math.remainder wraps theta into [-pi, pi])."""
    return math.hypot(x, y), abs(math.remainder(theta, 2.0 * math.pi))


def within_tolerance(position_error, heading_error, tol_position: float, tol_heading: float):
    """Position error <= tol_position and heading error <= tol_heading (elementwise; NaN is outside)."""
    return np.logical_and(np.asarray(position_error) <= tol_position, np.asarray(heading_error) <= tol_heading)


def time_reached(t: np.ndarray, inside: np.ndarray) -> float:
    """First sample time within tolerance (NaN if never)."""
    hits = np.flatnonzero(inside)
    return float(t[hits[0]]) if hits.size else math.nan


def time_to_tolerance(t: np.ndarray, inside: np.ndarray) -> float:
    """First sample time after which the trace stays within tolerance to its end (NaN if it ends outside)."""
    outside = np.flatnonzero(~np.asarray(inside, dtype=bool))
    if outside.size == 0:
        return float(t[0])
    last_out = outside[-1]
    return float(t[last_out + 1]) if last_out + 1 < len(t) else math.nan


@dataclass(frozen=True)
class ToleranceOutcome:
    """How a trace met the tolerance (see the module docstring for each field)."""

    reached: bool
    time_reached: float
    time_to_tolerance: float
    success: bool


def tolerance_outcome(t, position_error, heading_error, *, tol_position: float, tol_heading: float,
                      hold_time: float) -> ToleranceOutcome:
    """Reached / time to tolerance / success of a sampled trace of errors.

    ``t``, ``position_error`` and ``heading_error`` are 1-D of one length, t increasing.
    """
    tol_position = positive_number(tol_position, "tol_position")
    tol_heading = positive_number(tol_heading, "tol_heading")
    hold_time = nonnegative_number(hold_time, "hold_time")
    t = np.asarray(t, dtype=float).reshape(-1)
    position_error = np.asarray(position_error, dtype=float).reshape(-1)
    heading_error = np.asarray(heading_error, dtype=float).reshape(-1)
    if t.size == 0 or position_error.shape != t.shape or heading_error.shape != t.shape:
        raise MjoscError(
            f"t, position_error and heading_error must be 1-D of one nonzero length, got "
            f"{t.shape}, {position_error.shape}, {heading_error.shape}"
        )
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise MjoscError("t must be finite and strictly increasing")
    inside = within_tolerance(position_error, heading_error, tol_position, tol_heading)
    settled = time_to_tolerance(t, inside)
    first = time_reached(t, inside)
    success = not math.isnan(settled) and t[-1] - settled >= hold_time - _HOLD_SLACK
    return ToleranceOutcome(reached=not math.isnan(first), time_reached=first,
                            time_to_tolerance=settled, success=bool(success))


def pose_time_to_tolerance(t, pose, goal, tol_position: float, tol_heading: float) -> float:
    """:func:`time_to_tolerance` of world poses (T, 3) against a goal (3,) (checked arrays); nan if never
    (or when a pose is not finite)."""
    if not np.all(np.isfinite(pose)):
        return math.nan
    position, heading = pose_errors(to_goal_frame_unchecked(pose, goal))
    return time_to_tolerance(t, within_tolerance(position, heading, tol_position, tol_heading))
