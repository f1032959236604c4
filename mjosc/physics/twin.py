"""The kinematic twin: the ideal unicycle under the same feedback, and the per-interval prediction.

The twin is simulated exactly: the Brockett closed form on each interval
(:func:`mjosc.simulate`) and the exact map back to the pose.  The per-interval
prediction starts each interval from MuJoCo's own measured state and applies the
same held controls to the ideal model: its gap to the next measured state is
the *interval prediction error*.
"""

from __future__ import annotations

import copy
import functools

import numpy as np

from mjosc.theory.feedback import OscillatingFeedback
from mjosc.theory.lyapunov import scaled
from mjosc.theory.simulation import simulate_unchecked
from mjosc.theory.systems import DriftlessSystem, brockett
from mjosc.unicycle.coords import brockett_position_gaps, brockett_to_pose_unchecked

__all__ = ["brockett_system", "make_feedback", "twin_path", "held_flow", "interval_prediction_errors"]


@functools.lru_cache(maxsize=1)
def brockett_system() -> DriftlessSystem:
    """The Brockett integrator, built once (building it checks the rank condition)."""
    return brockett()


def make_feedback(eps: float, gamma: float, mode: str, branch: str | None) -> OscillatingFeedback:
    """The oscillating feedback with V = gamma |x|^2 / 2 on the Brockett integrator.

    A fresh shallow copy of one checked feedback per (eps, gamma, mode, branch): building
    one costs about a bracket rank check (much of a short run's fixed cost, and N times
    that in a batch), and a run's state lives in attributes the copy has of its own.
    """
    feedback = copy.copy(_checked_feedback(eps, gamma, mode, branch))
    feedback.reset()
    return feedback


@functools.lru_cache(maxsize=256)
def _checked_feedback(eps: float, gamma: float, mode: str, branch: str | None) -> OscillatingFeedback:
    return OscillatingFeedback(brockett_system(), eps, V=scaled(gamma), mode=mode, branch=branch)


def twin_path(feedback: OscillatingFeedback, x0, t: np.ndarray, goal, dt: float):
    """The twin's Brockett states and world poses at the times t, from x0 (its values at t only)."""
    feedback.reset()
    # classical: an ODE solve; 1e-8 is far below the millimetres compared here
    tolerances = {} if feedback.mode == "sampled" else {"rtol": 1e-8, "atol": 1e-10}
    trajectory = simulate_unchecked(feedback.system, feedback, np.asarray(x0, float), float(max(t[-1], dt)),
                                    feedback.mode, points_per_interval=2, **tolerances)
    states = trajectory.at(t)
    return states, brockett_to_pose_unchecked(states, goal)


def held_flow(x, u1, u2, h):
    """Exact Brockett states under piecewise-constant (u1, u2) held for durations h, from x:
    (x1, x2, x3) arrays of length len(h) + 1 (segment starts, then the end).

    With u constant, x3' = u1 x2 - u2 x1 is constant along the piece (its
    derivative u1 u2 - u2 u1 vanishes), so every piece is exact.
    """
    x1 = x[0] + np.concatenate([[0.0], np.cumsum(u1 * h)])
    x2 = x[1] + np.concatenate([[0.0], np.cumsum(u2 * h)])
    x3 = x[2] + np.concatenate([[0.0], np.cumsum(h * (u1 * x2[:-1] - u2 * x1[:-1]))])
    return x1, x2, x3


def interval_prediction_errors(interval_x, interval_first, u1, u2, h, eps, dt, completed) -> np.ndarray:
    """Position gap (m) between the held-control prediction and the measured state at each full interval's end.

    interval_x: measured Brockett states at the interval starts and at the end (n + 1, 3);
    interval_first: each interval's first segment, with the segment count appended;
    u1, u2, h: the segments' held inputs and durations; completed: intervals known to have run to their end.
    """
    predicted, measured = [], []
    for j in range(completed):
        a, b = interval_first[j], interval_first[j + 1]
        if abs(h[a:b].sum() - eps) > 0.5 * dt:
            continue  # a last, partial interval
        x1, x2, x3 = held_flow(interval_x[j], u1[a:b], u2[a:b], h[a:b])
        predicted.append((x1[-1], x2[-1], x3[-1]))
        measured.append(interval_x[j + 1])
    if not predicted or not np.all(np.isfinite(measured)):
        return np.zeros(0)
    return brockett_position_gaps(np.array(predicted, float), np.array(measured, float))
