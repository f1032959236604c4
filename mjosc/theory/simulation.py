"""Simulation of the closed loop on the ideal kinematic model.

``simulate(system, feedback, x0, t_final, mode=...)`` returns a
:class:`Trajectory`.

- Sampled mode (pi_eps-solutions): the gains are computed at t_j = j eps from
  x(t_j) and held over the interval; the control jumps at interval ends.  For
  the Brockett integrator the propagation is exact and closed form
  (:func:`brockett_propagate`; its end point is eq. ``x_representation``) and
  batched over many initial states.  Other systems are integrated interval by
  interval with DOP853.
- Classical mode: u = u(t, x(t)) with the gains re-evaluated continuously,
  integrated by an adaptive solver (``method``, ``rtol``, ``atol``, ``max_step``
  are the user's to set) with dense output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from mjosc.theory.brockett import brockett_gains_unchecked, brockett_path, brockett_propagate
from mjosc.theory.design import Gains
from mjosc.checks import bounded_count, choice, positive_number, short_repr, whole_number
from mjosc.errors import MjoscError
from mjosc.theory.feedback import OscillatingFeedback, check_mode, control_from_gains
from mjosc.theory.systems import DriftlessSystem


@dataclass
class Trajectory:
    """A closed-loop run on the kinematic model.

    t (T,); x (T, n) -- or (B, T, n) for a batch of initial states; u (T, m) or
    (B, T, m); V (T,) or (B, T).  ``sample_t`` and ``sample_x`` hold the
    sampling instants and states there (sampled mode).  :meth:`at` evaluates
    the state at any times: exactly for the Brockett closed form, from the
    solver's dense output otherwise.  With a bounded feedback the intervals
    are stretched: ``sample_t`` holds their variable starts, ``stretch`` the
    factors s_j and ``schedule`` the :class:`mjosc.theory.limits.IntervalSchedule`.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    V: np.ndarray
    mode: str
    eps: float
    method: str
    sample_t: np.ndarray | None = None
    sample_x: np.ndarray | None = None
    gains: list = field(default_factory=list, repr=False)
    _evaluate: object = field(default=None, repr=False)
    stretch: np.ndarray | None = None  # s_j per interval when the feedback has bounds (mjosc.theory.limits)
    schedule: object = field(default=None, repr=False)  # the mjosc.theory.limits.IntervalSchedule then

    @property
    def norm(self) -> np.ndarray:
        """|x(t)|, shape (T,) or (B, T)."""
        return np.linalg.norm(self.x, axis=-1)

    def at(self, times) -> np.ndarray:
        """States at the given times (within [0, t_final]): (len, n) or (B, len, n)."""
        times = np.atleast_1d(np.asarray(times, float))
        if np.any(~np.isfinite(times)) or np.any(times < -1e-12) or np.any(times > self.t[-1] + 1e-9):
            raise MjoscError(
                f"report times must lie in [0, {self.t[-1]:g}], got {times.tolist()}"
            )
        return self._evaluate(np.clip(times, 0.0, self.t[-1]))


SOLVER_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")
# The output grid and the per-interval loops are sized by t_final / eps and
# points_per_interval; refuse sizes that would not fit in memory or finish.
MAX_INTERVALS = 1_000_000
MAX_GRID_POINTS = 5_000_000
MAX_POINTS_PER_INTERVAL = 100_000


def check_grid(t_final: float, eps: float, points_per_interval: int = 40, *, t_name: str = "t_final",
               eps_name: str | None = "eps", points_name: str | None = "points_per_interval") -> int:
    """The number of sampling intervals of a run, after checking it and the grid fit the limits.

    Called before anything is allocated; the names are the caller's (the CLI passes its options).
    """
    fix = f"shorten {t_name}" + (f" or raise {eps_name}" if eps_name else "")
    grid_fix = f"{fix}, or lower {points_name}" if points_name else fix
    intervals = bounded_count(math.ceil(t_final / eps - 1e-9) if t_final / eps < 1e15 else math.inf,
                              MAX_INTERVALS, f"the number of sampling intervals {t_name} / {eps_name or 'eps'} = {t_final:g} / {eps:g}", fix)
    bounded_count(max(1, intervals) * (points_per_interval - 1) + 1, MAX_GRID_POINTS,
                  f"the output grid ({max(1, intervals)} intervals x {points_per_interval} points)",
                  grid_fix)
    return max(1, intervals)


def _check_solver_options(method, rtol, atol, max_step, points_per_interval):
    """The solver options as working values (the NaN tolerance that hung solve_ivp is refused here)."""
    from scipy.integrate import OdeSolver

    if method is not None and not (isinstance(method, type) and issubclass(method, OdeSolver)):
        method = choice(method, ("exact",) + SOLVER_METHODS, "method")
    rtol = positive_number(rtol, "rtol")
    atol = positive_number(atol, "atol")
    if max_step is not None:
        max_step = positive_number(max_step, "max_step")
    points_per_interval = whole_number(points_per_interval, "points_per_interval", minimum=2,
                                       maximum=MAX_POINTS_PER_INTERVAL)
    return method, rtol, atol, max_step, points_per_interval


def _initial_states(x0, n: int) -> np.ndarray:
    """x0 as a finite (n,) or (B, n) float array."""
    given = x0
    try:
        x0 = np.asarray(x0, dtype=float)
    except (TypeError, ValueError):
        raise MjoscError(f"x0 must be {n} finite numbers (or a batch of shape (B, {n})), got {short_repr(given)}") from None
    if x0.ndim not in (1, 2) or x0.shape[-1] != n or x0.shape[0] == 0:
        raise MjoscError(f"x0 must have shape ({n},) or (B, {n}), got {short_repr(given)} of shape {x0.shape}")
    if not np.all(np.isfinite(x0)):
        raise MjoscError(f"x0 must be finite, got {short_repr(x0)}")
    return x0


def _interval_grid(t_final: float, eps: float, points_per_interval: int):
    """Interval starts and per-interval output offsets covering [0, t_final]."""
    count = max(1, math.ceil(t_final / eps - 1e-9))
    starts = eps * np.arange(count)
    lengths = np.minimum(eps, t_final - starts)
    return starts, lengths


def simulate(
    system,
    feedback: OscillatingFeedback,
    x0,
    t_final: float,
    mode: str | None = None,
    *,
    method: str | None = None,
    points_per_interval: int = 40,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_step: float | None = None,
    max_evaluations: int | None = None,
) -> Trajectory:
    """Simulate x' = sum u_i f_i(x) under ``feedback`` from x0 over [0, t_final].

    Every argument is checked before the run starts (MjoscError naming the value):
    the output grid is limited to MAX_INTERVALS sampling intervals and
    MAX_GRID_POINTS points.

    Parameters
    ----------
    system:
        The DriftlessSystem (must be the feedback's).
    feedback:
        An :class:`OscillatingFeedback`.
    x0:
        Initial state (n,) or a batch (B, n).
    t_final:
        End time (> 0).
    mode:
        ``"sampled"`` or ``"classical"``; default: the feedback's mode.
    method:
        ``"exact"`` (Brockett closed form, sampled mode; the default there) or a
        scipy ``solve_ivp`` method name (default ``"DOP853"``).
    points_per_interval:
        Output points per sampling interval (the grid of ``t``).
    rtol, atol, max_step:
        Solver tolerances; ``max_step`` defaults to eps / (8 max|k|) in
        classical mode so that the oscillations are resolved.
    max_evaluations:
        Classical mode: a budget of right-hand-side evaluations (default none).  A
        classical solution can reach a set where the gains switch and chatter, where an
        adaptive solver's steps shrink without end; past the budget the run stops with
        MjoscError saying when and where.
    """
    if not isinstance(feedback, OscillatingFeedback):
        raise MjoscError(f"feedback must be a mjosc.OscillatingFeedback, got {type(feedback).__name__}")
    if not isinstance(system, DriftlessSystem):
        raise MjoscError(f"system must be a mjosc.DriftlessSystem, got {type(system).__name__}")
    if system is not feedback.system:
        if (system.n, system.m, system.name) != (feedback.system.n, feedback.system.m, feedback.system.name):
            raise MjoscError("the feedback was designed for another system; build it with this system")
    mode = check_mode(mode if mode is not None else feedback.mode)
    if mode != feedback.mode:
        if type(feedback) is not OscillatingFeedback:  # a subclass's design is not rebuilt from these fields
            raise MjoscError(f"{type(feedback).__name__} runs in {feedback.mode} mode only; "
                             f"leave mode unset or pass mode={feedback.mode!r}", parameters=("mode",))
        # The same design, evaluated the other way.
        feedback = OscillatingFeedback(
            feedback.system, feedback.eps, feedback.V, mode, branch=feedback.branch,
            S=feedback.S, frequencies=feedback.frequencies, closed_form=feedback.closed_form,
            bounds=feedback.bounds, margin=feedback.margin,
        )
    eps = feedback.eps
    t_final = positive_number(t_final, "t_final")
    method, rtol, atol, max_step, points_per_interval = _check_solver_options(
        method, rtol, atol, max_step, points_per_interval)
    x0 = _initial_states(x0, system.n)
    check_grid(t_final, eps, points_per_interval)
    if max_evaluations is not None:
        max_evaluations = whole_number(max_evaluations, "max_evaluations", minimum=1)
    return simulate_unchecked(system, feedback, x0, t_final, mode, method=method,
                              points_per_interval=points_per_interval, rtol=rtol, atol=atol, max_step=max_step,
                              max_evaluations=max_evaluations)


def simulate_unchecked(system, feedback: OscillatingFeedback, x0: np.ndarray, t_final: float, mode: str, *,
                       method: str | None = None, points_per_interval: int = 40, rtol: float = 1e-10,
                       atol: float = 1e-12, max_step: float | None = None,
                       max_evaluations: int | None = None) -> Trajectory:
    """:func:`simulate` of inputs already checked (x0 a float array (n,) or (B, n), mode the feedback's):
    for callers that checked them once, such as the kinematic twin of a MuJoCo run."""
    eps, batched = feedback.eps, x0.ndim == 2
    feedback.reset()  # a run starts with no frozen or followed gains
    if method is None:
        method = "exact" if (mode == "sampled" and feedback.closed_form) else "DOP853"
    if method == "exact" and not (mode == "sampled" and feedback.closed_form):
        raise MjoscError(
            "method='exact' is the Brockett closed form in sampled mode; use a solve_ivp method such as 'DOP853'"
        )
    if feedback.bounds:
        from mjosc.theory.limits import simulate_time_scaled

        return simulate_time_scaled(feedback, x0, t_final, method, points_per_interval, rtol, atol)
    if method == "exact":
        return _simulate_exact_brockett(feedback, x0, t_final, points_per_interval)
    runs = [
        _simulate_ode(system, feedback, x, t_final, mode, method, points_per_interval, rtol, atol, max_step,
                      max_evaluations)
        for x in (x0 if batched else x0[None])
    ]
    if not batched:
        return runs[0]
    first = runs[0]
    return Trajectory(
        t=first.t,
        x=np.stack([r.x for r in runs]),
        u=np.stack([r.u for r in runs]),
        V=np.stack([r.V for r in runs]),
        mode=mode, eps=eps, method=method,
        sample_t=first.sample_t,
        sample_x=None if first.sample_x is None else np.stack([r.sample_x for r in runs]),
        gains=[r.gains for r in runs],
        _evaluate=lambda times: np.stack([r._evaluate(times) for r in runs]),
    )


def _simulate_exact_brockett(feedback, x0, t_final, points_per_interval):
    eps = feedback.eps
    starts, lengths = _interval_grid(t_final, eps, points_per_interval)
    batched = x0.ndim == 2
    x = x0 if batched else x0[None]
    sample_x = [x]
    gains_history = []
    xs, us, ts = [], [], []
    # cos and sin of 2 pi s / eps on the output offsets, shared by every full
    # interval (|k| = 1 here; sign k only flips the sine).
    full = np.linspace(0.0, eps, points_per_interval)
    unit_cos, unit_sin = np.cos(2 * np.pi * full / eps), np.sin(2 * np.pi * full / eps)
    for j, (t0, length) in enumerate(zip(starts, lengths)):
        gains = brockett_gains_unchecked(x, eps, feedback.branch, feedback.V)
        v, a, k = gains.v, gains.a, gains.k.astype(float)
        w = 2 * np.pi * k / eps
        if length == eps:
            offsets, C, Sn = full, unit_cos, np.sign(k) * unit_sin
        else:
            offsets = np.linspace(0.0, length, points_per_interval)
            C, Sn = np.cos(w * offsets), np.sin(w * offsets)
        path = brockett_path(x[:, 0:1], x[:, 1:2], x[:, 2:3], v[:, 0:1], v[:, 1:2], a, w, C, Sn, offsets)
        # the last point of an interval is the first of the next: keep it once
        last = j == len(starts) - 1
        ts.append(t0 + (offsets if last else offsets[:-1]))
        xs.append(path if last else path[:, :-1])
        phase_cos, phase_sin = (C, Sn) if last else (C[..., :-1], Sn[..., :-1])
        # eq. S1 on the same offsets (the phase restarts at t_j = j eps)
        us.append(np.stack([v[:, 0:1] + a * phase_cos, v[:, 1:2] + a * phase_sin], axis=-1))
        x = path[:, -1]
        sample_x.append(x)
        gains_history.append(gains)
    sample_x = np.stack(sample_x, axis=1)  # (B, J + 1, 3)
    t = np.concatenate(ts)
    X = np.concatenate(xs, axis=1)
    U = np.concatenate(us, axis=1)
    V = feedback.V.value(X)

    def evaluate(times):
        j = np.clip(np.floor(times / eps + 1e-12).astype(int), 0, len(starts) - 1)
        out = np.empty((x0.shape[0] if batched else 1, len(times), 3))
        for idx in np.unique(j):
            sel = j == idx
            out[:, sel] = brockett_propagate(sample_x[:, idx], gains_history[idx], eps, times[sel] - starts[idx])
        return out if batched else out[0]

    sample_t = np.concatenate([starts, [t_final]])
    if not batched:
        X, U, V = X[0], U[0], V[0]
    return Trajectory(
        t=t, x=X, u=U, V=V, mode="sampled", eps=eps, method="exact",
        sample_t=sample_t, sample_x=sample_x if batched else sample_x[0], gains=gains_history, _evaluate=evaluate,
    )


def _interval_control(gains, t0: float, eps: float, m: int):
    """u(t) on the interval starting at t0.  Gains with their own ``control(offset)`` (the
    degree-2 design, whose car inputs follow the predicted path) take the offset from t0."""
    if hasattr(gains, "control"):
        return lambda t: gains.control(np.asarray(t, float) - t0)
    return lambda t: control_from_gains(t, gains, eps, m)


def _simulate_ode(system, feedback, x0, t_final, mode, method, points_per_interval, rtol, atol, max_step,
                  max_evaluations=None):
    eps = feedback.eps
    m = system.m
    starts, lengths = _interval_grid(t_final, eps, points_per_interval)
    if mode == "sampled":
        state = x0.copy()
        sample_x = [state]
        gains_history, solutions = [], []
        ts, xs, us = [], [], []
        for j, (t0, length) in enumerate(zip(starts, lengths)):
            gains = feedback.gains(state)
            control = _interval_control(gains, t0, eps, m)

            def rhs(t, y, control=control):
                return system.rhs(y, control(t))

            sol = solve_ivp(
                rhs, (t0, t0 + length), state, method=method, rtol=rtol, atol=atol, dense_output=True,
                **({"max_step": max_step} if max_step else {}),
            )
            if not sol.success:
                raise MjoscError(f"the solver failed on interval {j}: {sol.message}")
            offsets = np.linspace(0.0, length, points_per_interval)
            keep = offsets if j == len(starts) - 1 else offsets[:-1]
            ts.append(t0 + keep)
            xs.append(sol.sol(t0 + keep).T)
            us.append(control(t0 + keep))
            state = sol.y[:, -1].copy()
            sample_x.append(state)
            gains_history.append(gains)
            solutions.append(sol.sol)

        def evaluate(times):
            j = np.clip(np.floor(times / eps + 1e-12).astype(int), 0, len(starts) - 1)
            out = np.empty((len(times), system.n))
            for idx in np.unique(j):
                sel = j == idx
                out[sel] = solutions[idx](times[sel]).T
            return out

        t = np.concatenate(ts)
        X = np.concatenate(xs)
        return Trajectory(
            t=t, x=X, u=np.concatenate(us), V=np.array([feedback.V.value(x) for x in X]),
            mode=mode, eps=eps, method=method, sample_t=np.concatenate([starts, [t_final]]),
            sample_x=np.array(sample_x), gains=gains_history, _evaluate=evaluate,
        )

    # classical: the gains follow the state continuously
    kmax = max(1, int(np.max(np.abs(feedback.gains(x0).k))) if feedback.S else 1)
    step = max_step if max_step else eps / (8 * kmax)

    evaluations = [0]

    def rhs(t, y):
        if max_evaluations is not None:
            evaluations[0] += 1
            if evaluations[0] > max_evaluations:
                raise MjoscError(f"the ODE solver stalled: {max_evaluations:,} evaluations by t = {t:.4g} s of "
                                 f"{t_final:g} s, at |x| = {np.linalg.norm(y):.2g} (the classical gains likely "
                                 "chatter on a switching set there); raise max_evaluations or use mode 'sampled'",
                                 parameters=("max_evaluations",))
        return system.rhs(y, feedback.control(t, y))

    t_eval = np.unique(np.concatenate([np.linspace(0, t_final, len(starts) * (points_per_interval - 1) + 1)]))
    sol = solve_ivp(rhs, (0.0, t_final), x0, method=method, rtol=rtol, atol=atol, max_step=step,
                    dense_output=True, t_eval=t_eval)
    if not sol.success:
        raise MjoscError(f"the solver failed: {sol.message}")
    X = sol.y.T
    U = np.array([feedback.control(t, x) for t, x in zip(sol.t, X)])
    return Trajectory(
        t=sol.t, x=X, u=U, V=np.array([feedback.V.value(x) for x in X]), mode=mode, eps=eps, method=method,
        _evaluate=lambda times: sol.sol(times).T,
    )
