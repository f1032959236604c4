"""The kinematic twin: the ideal unicycle under the same feedback, and the per-interval prediction.

The twin is simulated exactly: in sampled mode the Brockett closed form on each
interval (what :func:`mjosc.simulate` computes, evaluated at the record times
only), in classical mode an ODE solve, and the exact map back to the pose.  The per-interval
prediction starts each interval from MuJoCo's own measured state and applies the
same held controls to the ideal model: its gap to the next measured state is
the *interval prediction error*.
"""

from __future__ import annotations

import copy
import functools
import math

import numpy as np

from mjosc.theory.brockett import brockett_gains_unchecked, brockett_propagate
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
    t_final = max(t[-1], dt)
    if feedback.mode == "sampled" and feedback.closed_form:
        states = _sampled_twin(feedback, np.asarray(x0, float), t, t_final)
    else:  # classical: an ODE solve; 1e-8 is far below the millimetres compared here
        trajectory = simulate_unchecked(feedback.system, feedback, np.asarray(x0, float), float(t_final),
                                        feedback.mode, points_per_interval=2, rtol=1e-8, atol=1e-10)
        states = trajectory.at(t)
    return states, brockett_to_pose_unchecked(states, goal)


def _sampled_twin(feedback: OscillatingFeedback, x0, t: np.ndarray, t_final: float) -> np.ndarray:
    """The exact sampled-mode path at the (sorted) times t: what :func:`mjosc.simulate`'s exact method
    gives there (the same intervals, gains and closed form), without its dense output grid.

    Each interval's gains come from its start state; one :func:`brockett_propagate` call gives the
    states at the interval's times and at its end, the next interval's start.  x0 (3,) or (B, 3)
    (one state and a batch of one agree to rounding: numpy squares a scalar and an array differently).
    """
    eps = feedback.eps
    count = max(1, math.ceil(t_final / eps - 1e-9))
    interval = np.clip(np.floor(t / eps + 1e-12).astype(int), 0, count - 1)  # as Trajectory.at assigns them
    bounds = np.searchsorted(interval, np.arange(count + 1))
    x, states = x0, np.empty(x0.shape[:-1] + (len(t), 3))
    for j in range(count):
        a, b = bounds[j], bounds[j + 1]
        start = eps * j
        gains = brockett_gains_unchecked(x, eps, feedback.branch, feedback.V)  # one state: on floats
        path = brockett_propagate(x, gains, eps, np.append(t[a:b] - start, min(eps, t_final - start)))
        states[..., a:b, :] = path[..., :-1, :]
        x = path[..., -1, :]
    return states


def held_flow(x, u1, u2, h):
    """Exact Brockett states under piecewise-constant (u1, u2) held for durations h, from x:
    (x1, x2, x3) arrays of length len(h) + 1 (segment starts, then the end).

    Batched: x (..., 3) with u1, u2, h (..., S) gives (..., S + 1) arrays, row by row
    the same numbers as one call per row.  With u constant, x3' = u1 x2 - u2 x1 is
    constant along the piece (its derivative u1 u2 - u2 u1 vanishes), so every piece is exact.
    """
    x = np.asarray(x, float)
    zero = np.zeros(np.shape(u1)[:-1] + (1,))
    x1 = x[..., 0, None] + np.concatenate([zero, np.cumsum(u1 * h, axis=-1)], axis=-1)
    x2 = x[..., 1, None] + np.concatenate([zero, np.cumsum(u2 * h, axis=-1)], axis=-1)
    x3 = x[..., 2, None] + np.concatenate([zero, np.cumsum(h * (u1 * x2[..., :-1] - u2 * x1[..., :-1]), axis=-1)],
                                          axis=-1)
    return x1, x2, x3


def interval_prediction_errors(interval_x, interval_first, u1, u2, h, eps, dt, completed) -> np.ndarray:
    """Position gap (m) between the held-control prediction and the measured state at each full interval's end.

    interval_x: measured Brockett states at the interval starts and at the end (n + 1, 3);
    interval_first: each interval's first segment, with the segment count appended;
    u1, u2, h: the segments' held inputs and durations; completed: intervals known to have run to their end.
    All full intervals are predicted in one batched :func:`held_flow` (rows padded to the longest).
    """
    first = np.asarray(interval_first[:completed + 1])
    if completed < 1:
        return np.zeros(0)
    a, count = first[:-1], np.diff(first)
    full = np.abs(np.add.reduceat(h[:first[-1]], a) - eps) <= 0.5 * dt  # interval durations
    if not np.any(full):
        return np.zeros(0)  # only a last, partial interval
    a, count = a[full], count[full]
    columns = np.arange(count.max())
    index = np.minimum(a[:, None] + columns, len(h) - 1)
    inside = columns < count[:, None]
    u1, u2, h = (np.where(inside, values[index], 0.0) for values in (u1, u2, h))
    x1, x2, x3 = held_flow(np.asarray(interval_x, float)[:completed][full], u1, u2, h)
    rows = np.arange(len(a))
    predicted = np.stack([x1[rows, count], x2[rows, count], x3[rows, count]], axis=1)
    measured = np.asarray(interval_x, float)[1:completed + 1][full]
    if not np.all(np.isfinite(measured)):
        return np.zeros(0)
    return brockett_position_gaps(predicted, measured)
