"""Fast parking of a differential drive within its limits: a planned, time-scaled transient.

:func:`plan_parking` designs the transient from one start pose: a few
intervals, each steering the Brockett state (goal frame, :mod:`mjosc.unicycle.coords`)
exactly to a waypoint, the last one to the goal (deadbeat).  Per interval it
chooses the basis (eq. ``S1`` or the windowed, continuous basis of
:mod:`mjosc.theory.smooth_controls`), the frequency |k|, the sign of k and the branch
of the quadratic; each interval lasts the shortest time that keeps the wheel
rim speed and the accelerations within ``margin`` x their limits (time scaling,
:mod:`mjosc.theory.limits`).  Since a driftless system has no time scale, an
interval's time under the limits does not depend on its nominal eps: the
design is the sequence of waypoints, chosen by Nelder-Mead on the predicted
total time, from seeds that turn, drive and turn.

The waypoints generalize the Lyapunov weights: with V = x' diag(gamma) x / 2
one exact interval maps x to (1 - eps gamma) x per coordinate, i.e. to a
waypoint on the way (``waypoints="weights"`` keeps |1 - eps gamma_i| < 1,
``"scalar"`` one gamma per interval, ``"free"`` any waypoint).

:class:`ParkingController` is the stepper for any loop (a robot, ROS 2, MuJoCo):
``command(t, pose) -> (v, w)``; at each interval start it steers from the
*measured* pose to the plan's waypoint, so deviations are corrected at every
sampling instant, and after the plan it keeps steering to the goal.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from mjosc.unicycle.coords import (HeadingUnwrapper, brockett_to_pose, pose_to_brockett, pose_to_brockett_unchecked,
                                   to_goal_frame, wrap_angle)
from mjosc.theory.design import check_branch
from mjosc.checks import positive_number
from mjosc.errors import MjoscError
from mjosc.theory.limits import check_margin
from mjosc.theory.smooth_controls import IntervalControl, _forms, _pad, check_window, steer_batch
from mjosc.unicycle import tolerance
from mjosc.unicycle.limits import TURTLEBOT3_BURGER, DiffDriveLimits, unicycle_velocities

__all__ = ["plan_parking", "ParkingPlan", "PlanInterval", "ParkingController", "time_to_tolerance",
           "WAYPOINT_MODES", "predicted_states"]

WAYPOINT_MODES = ("scalar", "weights", "free")
#: Samples of an interval's (v, w) table in :class:`ParkingController` (linear interpolation between them).
COMMAND_SAMPLES = 1025
#: Samples on which :class:`ParkingController` finds each interval's peaks (:func:`limited_interval`).
INTERVAL_SAMPLES = 257


def time_to_tolerance(t, pose_error_position, pose_error_heading, tol_position=0.01, tol_heading=0.02) -> float:
    """The first time after which position error <= tol_position and heading error <= tol_heading hold to the end.

    :func:`mjosc.unicycle.tolerance.time_to_tolerance` (the heading error is
    wrapped), but inf instead of NaN when the last sample is outside: a cost
    for the planner.
    """
    heading = np.abs(wrap_angle(np.asarray(pose_error_heading, float)))
    inside = tolerance.within_tolerance(pose_error_position, heading, tol_position, tol_heading)
    reached = tolerance.time_to_tolerance(np.asarray(t, float), inside)
    return math.inf if math.isnan(reached) else reached


@dataclass
class PlanInterval:
    """One planned interval: Brockett start and target, basis choice, duration and the (time-scaled) control."""

    start: np.ndarray
    target: np.ndarray
    duration: float
    window: int
    frequency: int
    k: int
    branch: str
    control: IntervalControl = field(repr=False)

    def as_dict(self) -> dict:
        return {"start": self.start.tolist(), "target": self.target.tolist(), "duration": self.duration,
                "window": self.window, "frequency": self.frequency, "k": self.k, "branch": self.branch,
                "a": self.control.design.get("a"), "v": self.control.design.get("v")}


@dataclass
class ParkingPlan:
    """A planned transient: intervals, the predicted time to tolerance and the options that made it."""

    start_pose: np.ndarray
    goal_pose: np.ndarray
    limits: DiffDriveLimits
    margin: float
    intervals: list
    predicted_time: float
    tol_position: float
    tol_heading: float
    options: dict = field(default_factory=dict)

    @property
    def total_time(self) -> float:
        return float(sum(i.duration for i in self.intervals))

    @property
    def starts(self) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum([i.duration for i in self.intervals])[:-1]])

    def sample(self, points_per_interval: int = 513):
        """(t, Brockett x, u, du) on the plan's intervals (exact closed form)."""
        ts, xs, us, dus = [], [], [], []
        for start, interval in zip(self.starts, self.intervals):
            tau = np.linspace(0.0, interval.duration, points_per_interval)
            ts.append(start + tau)
            xs.append(interval.control.path(interval.start, tau))
            us.append(interval.control(tau))
            dus.append(interval.control.rate(tau))
        return np.concatenate(ts), np.concatenate(xs), np.concatenate(us), np.concatenate(dus)

    def as_dict(self) -> dict:
        return {"start_pose": self.start_pose.tolist(), "goal_pose": self.goal_pose.tolist(),
                "limits": self.limits.as_dict(), "margin": self.margin, "predicted_time": self.predicted_time,
                "total_time": self.total_time, "intervals": [i.as_dict() for i in self.intervals],
                "options": self.options}


def _check_choice(values, check, name):
    values = tuple(values)
    if not values:
        raise MjoscError(f"{name} must not be empty")
    return tuple(check(v) for v in values)


def _check_frequency(f):
    if isinstance(f, bool) or int(f) != f or f < 1:
        raise MjoscError(f"frequencies must be positive integers, got {f!r}")
    return int(f)


def _check_k_sign(k):
    if k not in (None, 1, -1):
        raise MjoscError(f"k_signs must hold None (automatic), 1 or -1, got {k!r}")
    return k


class _Evaluator:
    """Interval durations under the limits for every (window, |k|, sign k, branch), vectorized."""

    def __init__(self, limits, margin, accelerations, windows, frequencies, k_signs, branches, samples, eps_min):
        self.bounds = limits.bounds(accelerations=accelerations)
        self.margin = margin
        self.options = list(itertools.product(windows, frequencies, k_signs, branches))
        self.tau = np.linspace(0.0, 1.0, samples)  # nominal eps = 1: the duration is the stretch
        self.eps_min = eps_min

    def candidates(self, starts, targets):
        """Coefficients (J, O, 2, Q) at eps = 1 and validity (J, O)."""
        blocks, valid = [], []
        for window, frequency, k_sign, branch in self.options:
            coefficients, _, a, _ = steer_batch(starts, targets, 1.0, window=window, frequency=frequency,
                                                k_sign=k_sign, branch=branch)
            blocks.append(coefficients)
            valid.append(np.isfinite(a))
        Q = max(b.shape[-1] for b in blocks)
        stacked = np.stack([_pad(np.nan_to_num(b), Q) for b in blocks], axis=1)
        return stacked, np.stack(valid, axis=1)

    def durations(self, starts, targets):
        """Durations (J, O) (inf where invalid) and the coefficients."""
        coefficients, valid = self.candidates(starts, targets)
        control = IntervalControl(coefficients, 1.0)
        x = control.path(np.broadcast_to(starts[:, None, :], coefficients.shape[:2] + (3,)), self.tau)
        stretch = _peak_stretch(self.bounds, self.margin, x, control(self.tau), control.rate(self.tau))
        return np.where(valid, np.maximum(stretch, self.eps_min), np.inf), coefficients

    def total(self, waypoints):
        """Predicted time through the waypoints (J + 1, 3), each interval's best option."""
        durations, _ = self.durations(waypoints[:-1], waypoints[1:])
        return float(np.sum(np.min(durations, axis=1)))


def _waypoints(params, x0, count, mode):
    """Waypoints (count + 1, 3) from x0 to 0 for the optimizer's parameters."""
    points = [x0]
    for j in range(count - 1):
        if mode == "scalar":
            points.append((1.0 - params[j]) * points[-1])
        elif mode == "weights":  # factor 1 - eps gamma_i = tanh(z_i): |1 - eps gamma_i| < 1
            points.append(np.tanh(params[3 * j:3 * j + 3]) * points[-1])
        else:
            points.append(params[3 * j:3 * j + 3])
    points.append(np.zeros(3))
    return np.array(points)


def _seeds(start_in_goal, x0, count, mode, extra=()):
    """Turn to face along the line to the goal (forwards or backwards), drive, turn; the straight contraction;
    and the caller's waypoints (``extra``, those with count - 1 points)."""
    seeds = [[(1.0 - (j + 1) / count) * x0 for j in range(count - 1)]]
    seeds += [list(np.asarray(points, float).reshape(-1, 3)) for points in extra
              if np.asarray(points).size == 3 * (count - 1)]
    bearing = math.atan2(-start_in_goal[1], -start_in_goal[0])
    for heading in (bearing, bearing + math.pi):
        heading = start_in_goal[2] + wrap_angle(heading - start_in_goal[2])
        turned = pose_to_brockett([start_in_goal[0], start_in_goal[1], heading])
        arrived = pose_to_brockett([0.0, 0.0, heading])
        seeds.append([arrived] if count == 2 else [turned, arrived] + [arrived * 0.5 ** j for j in range(1, count - 2)])
    out = []
    for points in seeds:
        if mode == "scalar":
            previous, params = x0, []
            for point in points:  # the contraction that best matches the point along the ray
                scale = float(point @ previous / max(previous @ previous, 1e-300))
                params.append(1.0 - scale)
                previous = scale * previous
            out.append(np.array(params))
        elif mode == "weights":
            previous, params = x0, []
            for point in points:
                ratio = np.clip(point / np.where(previous == 0, 1.0, previous), -0.95, 0.95)
                params.append(np.arctanh(ratio))
                previous = np.tanh(params[-1]) * previous
            out.append(np.concatenate(params))
        else:
            out.append(np.concatenate(points))
    return out


def plan_parking(start_pose, goal_pose=(0.0, 0.0, 0.0), limits: DiffDriveLimits = TURTLEBOT3_BURGER, *,
                 margin: float = 0.95, intervals=(2, 3), waypoints: str = "free", windows=(2, 4, 16),
                 frequencies=(1, 2), k_signs=(1, -1), branches=("+", "-"), accelerations: bool | None = None,
                 tol_position: float = 0.01, tol_heading: float = 0.02, eps_min: float = 0.1,
                 max_evaluations: int = 200, samples: int = 257, seeds=()) -> ParkingPlan:
    """Plan a fast transient from start_pose to goal_pose (world frame (x, y, heading)) within ``limits``.

    Parameters
    ----------
    limits:
        :class:`mjosc.unicycle.limits.DiffDriveLimits` (default TurtleBot3 Burger).
    margin:
        Every peak stays within margin x its limit (default 0.95).
    intervals:
        Numbers of intervals to try; the best plan wins (1 = one deadbeat interval).
    waypoints:
        ``"free"`` (any waypoint), ``"weights"`` (diagonal Lyapunov weights,
        each coordinate shrinks in magnitude) or ``"scalar"`` (one gamma per interval).
    windows, frequencies, k_signs, branches:
        Per-interval choices: window orders (0 = eq. ``S1``, >= 1 continuous),
        |k|, sign of k (None = automatic) and root ("+", "-", "min").
    accelerations:
        Respect the acceleration limits (default: when ``limits`` has them).
        Needs windows >= 1: eq. ``S1`` jumps at every sampling instant.
    tol_position, tol_heading:
        The tolerance of :func:`time_to_tolerance` for ``predicted_time``.
    eps_min:
        Shortest interval (s).
    max_evaluations, samples:
        Nelder-Mead budget per seed and samples per interval for the peaks
        (the final plan is evaluated on 2 x samples - 1).
    seeds:
        More starting points: intermediate waypoints (count - 1, 3) in
        Brockett coordinates of the goal frame, e.g. another plan's
        ``[i.target for i in plan.intervals[:-1]]``.
    """
    start_pose, goal_pose = np.asarray(start_pose, float), np.asarray(goal_pose, float)
    start_in_goal = to_goal_frame(start_pose, goal_pose)
    start_in_goal[2] = wrap_angle(start_in_goal[2])
    if not isinstance(limits, DiffDriveLimits):
        raise MjoscError(f"limits must be a DiffDriveLimits, got {type(limits).__name__}")
    margin = check_margin(margin)
    if waypoints not in WAYPOINT_MODES:
        raise MjoscError(f"unknown waypoints {waypoints!r}; choose one of {', '.join(WAYPOINT_MODES)}")
    counts = _check_choice(intervals, _check_frequency, "intervals")
    windows = _check_choice(windows, check_window, "windows")
    frequencies = _check_choice(frequencies, _check_frequency, "frequencies")
    k_signs = _check_choice(k_signs, _check_k_sign, "k_signs")
    branches = _check_choice(branches, check_branch, "branches")
    accelerations = limits.has_accelerations if accelerations is None else bool(accelerations)
    if accelerations and 0 in windows:
        raise MjoscError("eq. S1 (window 0) jumps at every sampling instant: with acceleration limits use "
                         "windows >= 1, or accelerations=False")
    tol_position, tol_heading = positive_number(tol_position, "tol_position"), positive_number(tol_heading,
                                                                                               "tol_heading")
    evaluator = _Evaluator(limits, margin, accelerations, windows, frequencies, k_signs, branches, int(samples),
                           positive_number(eps_min, "eps_min"))
    x0 = pose_to_brockett(start_in_goal)
    coarse = evaluator
    if accelerations or windows != (0,):
        # eq. S1 without accelerations finds the shape of the transient cheaply; the real options polish it
        coarse = _Evaluator(limits, margin, False, (0,), frequencies, k_signs, branches, int(samples),
                            evaluator.eps_min)
    found = []
    for count in counts:
        for seed in (_seeds(start_in_goal, x0, count, waypoints, seeds) if count > 1 else [np.zeros(0)]):
            found.append(_minimize(coarse, seed, x0, count, waypoints, max_evaluations))
    if coarse is not evaluator:
        found.sort(key=lambda item: item[0])
        found = [_minimize(evaluator, params, x0, count, waypoints, max_evaluations)
                 for _, params, count in found[:2]]
    _, params, count = min(found, key=lambda item: item[0])
    points = _waypoints(params, x0, count, waypoints)
    options = {"intervals": list(counts), "waypoints": waypoints, "windows": list(windows),
               "frequencies": list(frequencies), "k_signs": list(k_signs), "branches": list(branches),
               "accelerations": accelerations, "eps_min": evaluator.eps_min}
    fine = _Evaluator(limits, margin, accelerations, windows, frequencies, k_signs, branches, 2 * int(samples) - 1,
                      evaluator.eps_min)
    return _build_plan(points, fine, start_pose, goal_pose, limits, margin, tol_position, tol_heading, options)


def _minimize(evaluator, seed, x0, count, mode, max_evaluations):
    """(predicted time, parameters, count) after Nelder-Mead from the seed."""
    def objective(params):
        return evaluator.total(_waypoints(params, x0, count, mode))

    params = seed
    if count > 1:
        params = optimize.minimize(objective, seed, method="Nelder-Mead",
                                   options={"maxfev": int(max_evaluations), "xatol": 1e-5, "fatol": 1e-5}).x
    return objective(params), params, count


def _build_plan(points, evaluator, start_pose, goal_pose, limits, margin, tol_position, tol_heading, options):
    durations, coefficients = evaluator.durations(points[:-1], points[1:])
    chosen = np.argmin(durations, axis=1)
    intervals = []
    for j, o in enumerate(chosen):
        window, frequency, k_sign, branch = evaluator.options[o]
        nominal = windowed_control(points[j], points[j + 1], window, frequency, k_sign, branch)
        intervals.append(PlanInterval(start=points[j], target=points[j + 1], duration=float(durations[j, o]),
                                      window=window, frequency=frequency, k=nominal.design["k"], branch=branch,
                                      control=nominal.stretched(float(durations[j, o]))))
    plan = ParkingPlan(start_pose=start_pose, goal_pose=goal_pose, limits=limits, margin=margin,
                       intervals=intervals, predicted_time=math.inf, tol_position=tol_position,
                       tol_heading=tol_heading, options=options)
    t, x, _, _ = plan.sample()
    pose = brockett_to_pose(x)
    plan.predicted_time = time_to_tolerance(t, np.hypot(pose[:, 0], pose[:, 1]), pose[:, 2], tol_position,
                                            tol_heading)
    return plan


def windowed_control(x_start, x_end, window, frequency, k_sign, branch, eps: float = 1.0) -> IntervalControl:
    """The interval control (eps) of one plan choice, unchecked (k_sign None = automatic)."""
    coefficients, v1, a, k = steer_batch(np.asarray(x_start, float), np.asarray(x_end, float), eps, window=window,
                                         frequency=frequency, k_sign=k_sign, branch=branch)
    if not np.isfinite(a[0]):  # this sign of k has no real root from here: take the other
        coefficients, v1, a, k = steer_batch(np.asarray(x_start, float), np.asarray(x_end, float), eps,
                                             window=window, frequency=frequency, k_sign=None, branch=branch)
    design = {"v": [float(v1[0]), float((x_end[1] - x_start[1]) / eps)], "a": float(a[0]), "k": int(k[0]),
              "window": int(window), "branch": branch}
    return IntervalControl(coefficients[0], eps, design)


def limited_interval(x_start, x_end, *, window: int, frequency: int, k_sign, branch: str,
                     limits: DiffDriveLimits, margin: float, accelerations: bool, eps_min: float,
                     samples: int = 513) -> IntervalControl:
    """The windowed control from x_start to x_end, time-scaled to the shortest duration within the limits.

    Unchecked (the controller's hot path).  The peaks are those of
    :class:`_Evaluator` on the same grid, from the basis tables of
    :func:`_basis_on_grid`: u, du and the path are polynomials in the
    design's q = (v1, v2, a), so nothing but q and x_start is computed per call.
    """
    control = windowed_control(x_start, x_end, window, frequency, k_sign, branch)
    design = control.design
    q = np.array([design["v"][0], design["v"][1], design["a"]])
    linear, areas = _basis_on_grid(window, design["k"], int(samples))
    y = np.asarray(x_start, float)
    values = (q @ linear.reshape(3, -1)).reshape(-1, 6)
    u, du, U = values[:, 0:2], values[:, 2:4], values[:, 4:6]
    area = q @ (areas @ q)
    x = np.stack([y[0] + U[:, 0], y[1] + U[:, 1], y[2] + y[1] * U[:, 0] - y[0] * U[:, 1] + area], axis=-1)
    stretch = _peak_stretch(_limit_bounds(limits, accelerations), margin, x, u, du)
    return control.stretched(float(max(stretch, eps_min)))


def _peak_stretch(bounds, margin, x, u, du):
    """The smallest stretch s >= 0 keeping every bound's peak over the samples (axis -2 of x, u, du) within
    margin x its limit: an order-r bound scales like s^-r under u(t) -> u(t / s) / s."""
    stretch = 0.0
    for b in bounds:
        values = b.function(x, u, du) if b.order == 2 else b.function(x, u)
        peak = np.max(np.abs(values), axis=-1)
        stretch = np.maximum(stretch, (peak / (margin * b.limit)) ** (1.0 / b.order))
    return stretch


@functools.lru_cache(maxsize=32)
def _limit_bounds(limits: DiffDriveLimits, accelerations: bool) -> tuple:
    return limits.bounds(accelerations=accelerations)


@functools.lru_cache(maxsize=128)
def _basis_on_grid(window: int, k: int, samples: int):
    """The windowed basis (W e1, W e2, W (cos k theta, sin k theta)) at eps = 1 on ``samples`` points of [0, 1].

    Returns (linear, areas): the inputs, their rates and their integrals U
    side by side (3, T, 6), and the area forms (3, T, 3).  For u = q' basis,
    (u, du, U) = q' linear, and the swept area int_0^tau (u1 U2 - u2 U1) is the
    quadratic form q' (areas q) (polarization of the exact closed-form path
    from 0 under the six b_i + b_j, as :func:`mjosc.theory.smooth_controls._forms`
    does at tau = 1), so x(tau) = (y1 + U1, y2 + U2, y3 + y2 U1 - y1 U2 + area)
    from any y.
    """
    basis = _forms(window, k)[0]
    tau = np.linspace(0.0, 1.0, samples)
    n = np.arange(basis.shape[-1]) - basis.shape[-1] // 2
    inputs = IntervalControl(np.concatenate([basis, basis * (2j * np.pi * n)]), 1.0)(tau)  # u, then du/dtau
    rows, columns = np.triu_indices(3)
    path = IntervalControl(basis[rows] + basis[columns], 1.0).path(np.zeros(3), tau)  # from 0 under b_i + b_j
    pairs = np.zeros((3, 3, samples))  # the area under b_i + b_j: A_ii + A_jj + 2 A_ij, i.e. 4 A_ii on the diagonal
    pairs[rows, columns] = pairs[columns, rows] = path[..., 2]
    diagonal = 0.25 * np.diagonal(pairs).T  # (3, T)
    areas = 0.5 * (pairs - diagonal[:, None] - diagonal[None])
    areas[np.arange(3), np.arange(3)] = diagonal
    integrals = 0.5 * path[rows == columns, :, :2]  # b_i + b_i = 2 b_i
    tables = (np.concatenate([inputs[:3], inputs[3:], integrals], axis=-1), np.moveaxis(areas, 1, -1).copy())
    for table in tables:
        table.setflags(write=False)
    return tables


class ParkingController:
    """Limit-aware parking for any loop: ``command(t, pose) -> (v, w)``.

    Two designs, both re-planned from the *measured* pose at every interval
    start (feedback at the interval ends), every interval time-scaled to the
    limits (:func:`limited_interval`):

    * ``eps=None`` (default): the first call plans the transient from the pose
      it is given (:func:`plan_parking` with ``plan_options``); each interval
      then steers from the measured pose to the plan's next waypoint (the last
      one is the goal), and after the plan the controller keeps steering to the
      goal in intervals of at least ``hold_eps`` seconds;
    * ``eps`` given (the base interval): every interval steers from the measured
      x to (1 - gamma eps) x (the contraction of eq. ``S1`` with V = gamma |x|^2 / 2),
      lasting eps, or longer where the limits need it.

    Within an interval the command is the design's (v, w) = (u2 + across u1, u1)
    along the interval's exact predicted path (the unicycle map of
    :mod:`mjosc.unicycle.coords`, tabulated at the interval start and
    interpolated linearly), so every command stays within margin x the limits
    the interval was time-scaled to, whatever the robot does in between; the
    measured pose enters at every interval start.  (Evaluating the map at the
    measured pose instead let the rim speed reach 0.234 m/s on MuJoCo where a
    lagging robot turned at a large heading.)  The windowed basis starts and ends
    every interval at rest, so the commands are continuous.

    Parameters
    ----------
    goal:
        Goal pose (x, y, heading), world frame.
    limits:
        :class:`mjosc.unicycle.limits.DiffDriveLimits` (default TurtleBot3 Burger).
    margin:
        Peaks stay within margin x limits (default 0.95).
    hold_eps:
        Shortest interval after the plan (s, default 1).
    plan_options:
        Keyword options of :func:`plan_parking` (windows, intervals, ...).
    eps, gamma:
        Base interval (s; None: plan the transient) and Lyapunov scale (default None: 1 / eps,
        the deadbeat contraction gamma eps = 1); |1 - gamma eps| < 1 is needed.
    window:
        Window order of the base-eps intervals and of the hold intervals' default (default 4).

    After (or during) a run: ``interval_starts``, ``interval_lengths``,
    ``interval_states`` (Brockett x measured at each start) and ``interval_targets``.
    """

    def __init__(self, goal=(0.0, 0.0, 0.0), limits: DiffDriveLimits = TURTLEBOT3_BURGER, *, margin: float = 0.95,
                 hold_eps: float = 1.0, plan_options: dict | None = None, eps: float | None = None,
                 gamma: float | None = None, window: int = 4):
        self.goal = np.asarray(goal, float)
        if self.goal.shape != (3,) or not np.all(np.isfinite(self.goal)):
            raise MjoscError(f"goal must be a finite pose (x, y, heading), got {goal!r}")
        if not isinstance(limits, DiffDriveLimits):
            raise MjoscError(f"limits must be a DiffDriveLimits, got {type(limits).__name__}")
        self.limits, self.margin = limits, check_margin(margin)
        self.hold_eps = positive_number(hold_eps, "hold_eps")
        self.eps = None if eps is None else positive_number(eps, "eps")
        if gamma is None:
            gamma = 1.0 if eps is None else 1.0 / self.eps
        self.gamma = positive_number(gamma, "gamma")
        if self.eps is not None and not abs(1.0 - self.gamma * self.eps) < 1.0:
            raise MjoscError(f"gamma eps = {self.gamma * self.eps:g} is no contraction: one interval maps x to "
                             f"(1 - gamma eps) x; choose gamma < {2.0 / self.eps:g} (default 1 / eps, deadbeat)")
        self.window = check_window(window)
        if self.window == 0:
            raise MjoscError("the controller needs continuous commands: window >= 1 (eq. S1 jumps at every t_j)")
        self.plan_options = dict(plan_options or {})
        if 0 in tuple(self.plan_options.get("windows", (1,))):
            raise MjoscError("the controller needs continuous commands: windows >= 1 (eq. S1 jumps at every t_j)")
        self.reset()

    def reset(self) -> None:
        """Forget the plan and the intervals (a new run)."""
        self.plan: ParkingPlan | None = None
        self.interval_starts: list = []
        self.interval_lengths: list = []
        self.interval_states: list = []
        self.interval_targets: list = []
        self._unwrap = HeadingUnwrapper(self.goal[2])
        self._index, self._start, self._end, self._control = -1, 0.0, -math.inf, None

    @property
    def predicted_time(self) -> float:
        """The plan's predicted time to tolerance from the first command's time (inf before planning)."""
        return math.inf if self.plan is None else self.plan.predicted_time

    def plan_finished(self, t: float) -> bool:
        """Whether the plan has run out by time t: its intervals are done and so is the interval after them,
        steering to the goal (a :meth:`command` at t would start another such interval); False before planning."""
        return self.plan is not None and self._index >= len(self.plan.intervals) and t >= self._end - 1e-9

    def command(self, t: float, pose) -> tuple:
        """(v, w) at time t for the measured world pose (x, y, heading; heading wrapped or not)."""
        t = float(t)
        pose = np.asarray(pose, float)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)) or not math.isfinite(t):
            raise MjoscError(f"command needs a finite time and pose (x, y, heading), got {t!r}, {pose.tolist()}")
        pose = np.array([pose[0], pose[1], self._unwrap(pose[2])])  # unwrapped every call: the stream is continuous
        if self.plan is None and self.eps is None:
            self.plan = plan_parking(pose, self.goal, self.limits, margin=self.margin, **self.plan_options)
        if t >= self._end - 1e-9:
            x = pose_to_brockett_unchecked(pose, self.goal)
            if self._index < 0:
                self._fill_tables()
            self._index += 1
            target, self._control = self._interval(self._index, x)
            self._start, self._end = t, t + self._control.eps
            tau = np.linspace(0.0, self._control.eps, COMMAND_SAMPLES)
            self._table = (tau,) + unicycle_velocities(self._control.path(x, tau), self._control(tau))
            for log, value in ((self.interval_starts, t), (self.interval_lengths, self._control.eps),
                               (self.interval_states, x), (self.interval_targets, target)):
                log.append(value)
        tau, v, w = self._table
        offset = t - self._start
        return float(np.interp(offset, tau, v)), float(np.interp(offset, tau, w))

    def _fill_tables(self) -> None:
        """Tabulate the bases of this design's intervals (:func:`_basis_on_grid`, both signs of k) before the
        first one, with the plan: each interval's prediction is then only the q-polynomial, a bounded cost
        per control period as a real loop needs (a choice not filled here is filled when first used)."""
        hold_window = self.window if self.plan is None else self.plan.intervals[-1].window
        choices = {(hold_window, 1)}
        if self.plan is not None:
            choices |= {(i.window, abs(i.k)) for i in self.plan.intervals}
        for (window, frequency), sign in itertools.product(choices, (1, -1)):
            _basis_on_grid(window, sign * frequency, INTERVAL_SAMPLES)

    def _interval(self, index: int, x: np.ndarray):
        """(target, time-scaled control) of interval ``index`` from the Brockett state x."""
        plan = self.plan
        if plan is not None and index < len(plan.intervals):
            planned = plan.intervals[index]
            target, eps_min = planned.target, plan.options["eps_min"]
            choice = (planned.window, planned.frequency, int(np.sign(planned.k)), planned.branch)
        elif plan is None:
            target, eps_min = (1.0 - self.gamma * self.eps) * x, self.eps
            choice = (self.window, 1, None, "min")
        else:
            target, eps_min = np.zeros(3), self.hold_eps
            choice = (plan.intervals[-1].window, 1, None, "min")
        window, frequency, k_sign, branch = choice
        accelerations = self.limits.has_accelerations if plan is None else plan.options["accelerations"]
        control = limited_interval(x, target, window=window, frequency=frequency, k_sign=k_sign, branch=branch,
                                   limits=self.limits, margin=self.margin, accelerations=accelerations,
                                   eps_min=eps_min, samples=INTERVAL_SAMPLES)
        return target, control

    def predict(self, x0, t_final: float, *, period: float = 0.0) -> list:
        """The intervals on the exact kinematic model from Brockett x0 over [0, t_final]: [(start, x, control)].

        The same design as :meth:`command` (call it first, or give the plan a
        pose: ``eps=None`` needs ``self.plan``); each interval ends exactly at its
        target.  ``period`` > 0 starts every interval at the next multiple of
        it, as a loop calling :meth:`command` every ``period`` seconds does.
        """
        if self.plan is None and self.eps is None:
            raise MjoscError("predict needs the plan: call command() once (or set eps for the base-eps design)")
        intervals, t, x, index = [], 0.0, np.asarray(x0, float), 0
        while t < t_final:
            _, control = self._interval(index, x)
            intervals.append((t, x, control))
            x, index = control.endpoint(x), index + 1
            t += control.eps
            if period > 0:
                t = math.ceil(t / period - 1e-9) * period
        return intervals


def predicted_states(intervals, t) -> np.ndarray:
    """Brockett states at the times t (T,) along :meth:`ParkingController.predict`'s intervals (exact)."""
    t = np.asarray(t, float)
    out = np.empty((len(t), 3))
    starts = np.array([start for start, _, _ in intervals])
    index = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(intervals) - 1)
    for j in np.unique(index):
        start, x, control = intervals[j]
        chosen = index == j
        out[chosen] = control.path(x, np.clip(t[chosen] - start, 0.0, control.eps))
    return out
