"""Differential-drive limits in Brockett coordinates: wheel rim speed and accelerations.

A differential drive's real speed limit is each wheel's rim speed,
|v +- (track / 2) w| = |v| + (track / 2) |w| <= wheel_speed_max; its turn-rate
limit 2 wheel_speed_max / track (2.75 rad/s for the TurtleBot3 Burger; the
datasheet's 2.84 rad/s) is the same limit at v = 0.  Accelerations are
limited separately (Nav2's defaults 2.5 m/s^2 and 3.2 rad/s^2).

With the exact unicycle <-> Brockett map of :mod:`mjosc.unicycle.coords`
(x1 = th, x2 = x cos th + y sin th, x3 = 2 (x sin th - y cos th) - th x2, goal
frame), the across-track offset is (x3 + x1 x2) / 2 and

    w = u1,   v = u2 + (x3 + x1 x2) / 2 u1,
    w' = u1', v' = u2' + (x3 + x1 x2) / 2 u1' + x2 u1^2

(the offset's rate is w x2), so the limits are functions of the Brockett
state, input and input rate: :class:`mjosc.theory.limits.Bound` objects of order 1
(speeds, scale like 1/s) and 2 (accelerations, 1/s^2).

The older one-interval design of ``--fit-limits`` is here too: :func:`kinematic_peaks`
predicts the peaks of |v| and |w| of the ideal sampled loop from the Brockett closed form, and
:func:`choose_gamma_eps` picks gamma and eps so that they fit a box of limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjosc.checks import pose as check_pose
from mjosc.checks import positive_number
from mjosc.errors import MjoscError
from mjosc.theory.brockett import brockett_gains, brockett_propagate
from mjosc.theory.design import Gains, check_eps
from mjosc.theory.limits import Bound, control_rate_from_gains
from mjosc.theory.feedback import control_from_gains
from mjosc.theory.lyapunov import scaled
from mjosc.unicycle.coords import brockett_to_pose, from_goal_frame, pose_to_brockett, to_goal_frame, wrap_angle

__all__ = [
    "DiffDriveLimits", "TURTLEBOT3_BURGER", "unicycle_velocities", "unicycle_accelerations", "wheel_speeds",
    "interval_peaks", "kinematic_peaks", "GammaEpsChoice", "choose_gamma_eps",
]


@dataclass(frozen=True)
class DiffDriveLimits:
    """Limits of a differential drive (or any unicycle-like robot).

    wheel_speed_max: rim speed of each wheel (m/s), or None for a robot
    without a rim limit (then track may be None); track: distance between the
    wheels (m); linear_acceleration_max (m/s^2) and angular_acceleration_max
    (rad/s^2): None for no acceleration limit; v_max (m/s), w_max (rad/s): a
    (v, w) box on top of the rim limit (the rolling disk's limits), None for none.
    At least one speed limit (rim, v_max or w_max) is needed.
    """

    wheel_speed_max: float | None
    track: float | None
    linear_acceleration_max: float | None = None
    angular_acceleration_max: float | None = None
    v_max: float | None = None
    w_max: float | None = None

    def __post_init__(self):
        names = ("wheel_speed_max", "track", "linear_acceleration_max", "angular_acceleration_max", "v_max", "w_max")
        for name in names:
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, positive_number(value, name))
        if self.wheel_speed_max is not None and self.track is None:
            raise MjoscError("a wheel rim-speed limit needs the track (distance between the wheels)")
        if self.wheel_speed_max is None and self.v_max is None and self.w_max is None:
            raise MjoscError("limits need at least one speed limit: wheel_speed_max (with track), v_max or w_max")

    @property
    def turn_rate_max(self) -> float:
        """The largest turn rate: the rim limit when turning in place, 2 wheel_speed_max / track (rad/s),
        or w_max if lower (inf without either)."""
        rim = math.inf if self.wheel_speed_max is None else 2.0 * self.wheel_speed_max / self.track
        return min(rim, math.inf if self.w_max is None else self.w_max)

    @property
    def has_accelerations(self) -> bool:
        return self.linear_acceleration_max is not None or self.angular_acceleration_max is not None

    def bounds(self, *, accelerations: bool = True) -> tuple:
        """The limits as :class:`mjosc.theory.limits.Bound` on the Brockett (x, u[, du]) of the goal frame."""
        out = []
        if self.wheel_speed_max is not None:
            half_track = 0.5 * self.track

            def rim(x, u):
                v, w = unicycle_velocities(x, u)
                return np.abs(v) + half_track * np.abs(w)

            out.append(Bound("wheel rim speed", rim, self.wheel_speed_max, order=1))
        if self.v_max is not None:
            out.append(Bound("|v|", lambda x, u: unicycle_velocities(x, u)[0], self.v_max, order=1))
        if self.w_max is not None:
            out.append(Bound("|w|", lambda x, u: u[..., 0], self.w_max, order=1))
        if accelerations and self.linear_acceleration_max is not None:
            out.append(Bound("linear acceleration", lambda x, u, du: unicycle_accelerations(x, u, du)[0],
                             self.linear_acceleration_max, order=2))
        if accelerations and self.angular_acceleration_max is not None:
            out.append(Bound("angular acceleration", lambda x, u, du: du[..., 0],
                             self.angular_acceleration_max, order=2))
        return tuple(out)

    def as_dict(self) -> dict:
        return {"wheel_speed_max": self.wheel_speed_max, "track": self.track,
                "linear_acceleration_max": self.linear_acceleration_max,
                "angular_acceleration_max": self.angular_acceleration_max, "v_max": self.v_max,
                "w_max": self.w_max}


#: TurtleBot3 Burger: 0.22 m/s at the rim, 0.16 m track, Nav2's default accelerations.
TURTLEBOT3_BURGER = DiffDriveLimits(wheel_speed_max=0.22, track=0.16, linear_acceleration_max=2.5,
                                    angular_acceleration_max=3.2)


def _across(x):
    return 0.5 * (x[..., 2] + x[..., 0] * x[..., 1])


def unicycle_velocities(x, u):
    """(v, w) from Brockett state x (..., 3) and input u (..., 2): w = u1, v = u2 + across u1."""
    x, u = np.asarray(x, float), np.asarray(u, float)
    return u[..., 1] + _across(x) * u[..., 0], u[..., 0]


def unicycle_accelerations(x, u, du):
    """(v', w') from Brockett x, u and du/dt: w' = u1', v' = u2' + across u1' + x2 u1^2."""
    x, u, du = (np.asarray(a, float) for a in (x, u, du))
    return du[..., 1] + _across(x) * du[..., 0] + x[..., 1] * u[..., 0] ** 2, du[..., 0]


def wheel_speeds(v, w, track: float):
    """(left, right) rim speeds v -+ (track / 2) w."""
    v, w = np.asarray(v, float), np.asarray(w, float)
    return v - 0.5 * track * w, v + 0.5 * track * w


def interval_peaks(x_start, control, eps: float | None = None, *, track: float = TURTLEBOT3_BURGER.track,
                   samples: int = 513) -> dict:
    """Peaks of |v|, |w|, the rim speed and |v'|, |w'| over one interval, from the closed-form path.

    ``control`` is eq. ``S1``'s :class:`mjosc.theory.design.Gains` (then ``eps`` is
    the interval; path by :func:`mjosc.theory.simulation.brockett_propagate`) or a
    :class:`mjosc.theory.smooth_controls.IntervalControl` (its own path and eps).
    x_start is the Brockett state at the interval start (goal frame).
    For eq. ``S1`` the accelerations are those inside the interval: u jumps at its ends.
    """
    from mjosc.theory.feedback import control_from_gains
    from mjosc.theory.brockett import brockett_propagate
    from mjosc.theory.smooth_controls import IntervalControl

    x_start = np.asarray(x_start, float)
    if isinstance(control, Gains):
        if eps is None:
            raise MjoscError("interval_peaks needs eps with eq. S1 gains")
        offsets = np.linspace(0.0, eps, samples)
        path = brockett_propagate(x_start, control, eps, offsets)
        u = control_from_gains(offsets, control, eps, 2)
        du = control_rate_from_gains(offsets, control, eps, 2)
    elif isinstance(control, IntervalControl):
        offsets = np.linspace(0.0, control.eps, samples)
        path, u, du = control.path(x_start, offsets), control(offsets), control.rate(offsets)
    else:
        raise MjoscError(f"control must be Gains or an IntervalControl, got {type(control).__name__}")
    v, w = unicycle_velocities(path, u)
    dv, dw = unicycle_accelerations(path, u, du)
    return {"v": float(np.max(np.abs(v))), "w": float(np.max(np.abs(w))),
            "wheel": float(np.max(np.abs(v) + 0.5 * track * np.abs(w))),
            "dv": float(np.max(np.abs(dv))), "dw": float(np.max(np.abs(dw)))}


def kinematic_peaks(start, goal=(0.0, 0.0, 0.0), *, eps: float, gamma: float = 1.0, branch: str = "min",
                    horizon: float | None = None, points_per_interval: int = 64, settle: float = 1e-3):
    """Predicted peaks (max |v|, max |w|) of the ideal closed loop (sampled mode), from the closed form.

    The twin is propagated exactly interval by interval; on each interval u(t)
    is eq. ``S1`` and (v, w) = (u2 + (x sin th - y cos th) u1, u1) along the
    exact pose.  Stops after ``horizon`` seconds (default: until |x| has fallen
    below ``settle`` times its start value, at most 400 intervals).
    """
    eps = check_eps(eps)
    gamma = positive_number(gamma, "gamma")
    start = check_pose(start, "start")
    goal = check_pose(goal, "goal")
    q = to_goal_frame(start, goal)
    q[2] = wrap_angle(q[2])
    x = pose_to_brockett(from_goal_frame(q, goal), goal)
    norm0 = max(float(np.linalg.norm(x)), 1e-300)
    n_max = 400 if horizon is None else max(1, math.ceil(positive_number(horizon, "horizon") / eps - 1e-9))
    s = np.linspace(0.0, eps, int(points_per_interval), endpoint=False)
    V = scaled(gamma)
    v_peak = w_peak = 0.0
    for _ in range(n_max):
        gains = brockett_gains(x, eps, branch=branch, V=V)
        path = brockett_propagate(x, gains, eps, s)
        u = control_from_gains(s, gains, eps, 2)
        p = brockett_to_pose(path)  # goal frame (goal = origin)
        across = p[:, 0] * np.sin(p[:, 2]) - p[:, 1] * np.cos(p[:, 2])
        v_peak = max(v_peak, float(np.max(np.abs(u[:, 1] + across * u[:, 0]))))
        w_peak = max(w_peak, float(np.max(np.abs(u[:, 0]))))
        x = brockett_propagate(x, gains, eps, eps)
        if horizon is None and np.linalg.norm(x) < settle * norm0:
            break
    return v_peak, w_peak


@dataclass
class GammaEpsChoice:
    """A (gamma, eps) pair whose predicted peaks fit the limits.

    ``contraction`` = gamma eps: one ideal interval maps x to (1 - gamma eps) x.
    """

    gamma: float
    eps: float
    v_peak: float
    w_peak: float
    contraction: float

    def as_dict(self) -> dict:
        return {"gamma": self.gamma, "eps": self.eps, "v_peak": self.v_peak, "w_peak": self.w_peak,
                "contraction": self.contraction}


def choose_gamma_eps(start, goal=(0.0, 0.0, 0.0), *, v_max: float, w_max: float, margin: float = 0.8,
                     contraction: float = 1.0, eps_min: float = 0.25, eps_max: float = 120.0,
                     growth: float = 1.1, branch: str = "min", resolution: float = 0.01) -> GammaEpsChoice:
    """Pick gamma and eps for a start pose so that the predicted peaks of |v|, |w| stay within limits.

    With gamma = contraction / eps fixed by the wanted contraction per interval
    (default 1: the ideal loop reaches the goal in one interval), the closed
    form's amplitudes fall as eps grows (a is about sqrt(2 pi gamma |x3| / eps)
    = sqrt(2 pi contraction |x3|) / eps), so the fastest choice is the smallest
    eps on the geometric grid eps_min * growth^i (rounded to ``resolution``
    seconds, so that it is a whole number of physics steps of 0.5 or 2 ms) whose
    :func:`kinematic_peaks` lie within ``margin`` x (v_max, w_max).  The margin
    leaves room for the physical robot deviating from the kinematic one.
    Raises MjoscError when even eps_max does not fit.
    """
    v_max = positive_number(v_max, "v_max")
    w_max = positive_number(w_max, "w_max")
    margin = positive_number(margin, "margin")
    contraction = positive_number(contraction, "contraction")
    if contraction > 1.0:
        raise MjoscError(f"contraction = gamma eps must lie in (0, 1], got {contraction!r}")
    eps_min, eps_max = positive_number(eps_min, "eps_min"), positive_number(eps_max, "eps_max")
    growth, resolution = positive_number(growth, "growth"), positive_number(resolution, "resolution")
    if growth <= 1.0:
        raise MjoscError(f"growth must be > 1, got {growth!r}")
    start = check_pose(start, "start")
    goal = check_pose(goal, "goal")
    eps = eps_min
    while eps <= eps_max * (1 + 1e-12):
        e = max(resolution, round(eps / resolution) * resolution)
        gamma = contraction / e
        v, w = kinematic_peaks(start, goal, eps=e, gamma=gamma, branch=branch)
        if v <= margin * v_max and w <= margin * w_max:
            return GammaEpsChoice(gamma=gamma, eps=e, v_peak=v, w_peak=w, contraction=contraction)
        eps *= growth
    reason = (f"no eps up to {eps_max:g} s keeps the predicted peaks from {start.tolist()} within {margin:g} x "
              f"(v_max = {v_max:g} m/s, w_max = {w_max:g} rad/s) at contraction {contraction:g}")
    error = MjoscError(f"{reason}; raise eps_max or the limits")
    error.reason = reason  # without the fix, for callers that offer their own (fit_limits)
    raise error
