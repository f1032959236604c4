"""The oscillating feedback eq. ``S1``.

u(t, x) = v(x) + sum_{(j,l) in S} a_jl(x) (cos(2 pi k_jl t / eps) e_j + sin(2 pi k_jl t / eps) e_l),
with t the global time.  In ``"sampled"`` mode the coefficients are frozen at
the sampling instants t_j = j eps (pi_eps-solutions, section ``sect_sampling``);
in ``"classical"`` mode they are re-evaluated at the current state.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from mjosc.theory.brockett import brockett_gains
from mjosc.theory.design import Gains, check_branch, check_eps, solve_gains
from mjosc.checks import choice, finite_number
from mjosc.errors import DivergenceWarning, MjoscError
from mjosc.theory.lie import check_rank, choose_brackets, validate_pairs
from mjosc.theory.lyapunov import as_lyapunov, quadratic_gain
from mjosc.theory.systems import DriftlessSystem, as_state

MODES = ("sampled", "classical")
# Beyond 2^52 intervals t / eps has no fractional digits left in float64.
MAX_PHASE_INTERVALS = 2.0**52
DEFAULT_BRANCH = {"sampled": "min", "classical": "+"}


def check_mode(mode: str) -> str:
    return choice(mode, MODES, "mode")


def control_from_gains(t, gains: Gains, eps: float, m: int) -> np.ndarray:
    """eq. ``S1`` for fixed gains; t scalar -> (m,), t of shape (T,) -> (T, m).

    Batched gains (v of shape (B, m)) give (B, m) or (B, T, m).
    """
    t = np.asarray(t, dtype=float)
    v = np.asarray(gains.v, float)
    a = np.asarray(gains.a, float)
    k = np.asarray(gains.k, float)
    batch = v.shape[:-1]
    # phase[..., T, s]
    tt = t.reshape(t.shape + (1,))
    if batch:
        tt = tt.reshape((1,) * len(batch) + tt.shape)
        kk = k.reshape(batch + (1,) * t.ndim + k.shape[-1:])
        aa = a.reshape(batch + (1,) * t.ndim + a.shape[-1:])
        vv = v.reshape(batch + (1,) * t.ndim + (m,))
    else:
        kk, aa, vv = k, a, v
    phase = 2 * np.pi * kk * tt / eps
    cos, sin = aa * np.cos(phase), aa * np.sin(phase)
    u = np.broadcast_to(vv, cos.shape[:-1] + (m,)).copy()
    for s, (j, l) in enumerate(gains.S):
        u[..., j] += cos[..., s]
        u[..., l] += sin[..., s]
    return u


def check_contraction(V, eps: float) -> None:
    """Warn (DivergenceWarning) when a sampled design's ideal interval map x -> (I - eps P) x does not contract.

    One exact sampled interval of a nilpotent system maps x to x - eps grad V(x)
    (eq. ``Sigma1``), i.e. to (I - eps P) x for V = x'Px/2; with eps lambda_max(P) >= 2
    (gamma eps >= 2 for V = gamma |x|^2/2) some direction is multiplied by
    |1 - eps lambda| >= 1 every interval and the loop diverges (exactly: by that
    factor).  A warning, not an error, since the regime is legitimate to study;
    the ``mjosc`` command refuses it.
    """
    if V.matrix is None:
        return
    largest = float(np.linalg.eigvalsh(V.matrix).max())
    if eps * largest >= 2:
        factor = 1 - eps * largest
        gamma = quadratic_gain(V)
        what = f"gamma eps = {gamma:g} x {eps:g}" if gamma is not None else f"eps lambda_max(P) = {eps:g} x {largest:g}"
        warnings.warn(
            f"{what} = {eps * largest:g} >= 2: each sampled interval multiplies the state by "
            f"1 - {eps * largest:g} = {factor:g}, so it does not decay; choose eps < {2 / largest:g} "
            f"(gamma eps = 1 reaches the origin in one interval)",
            DivergenceWarning, stacklevel=3,
        )


def _needs_degree_two(system) -> bool:
    """True when the fields and all first-order brackets do not span R^n at the origin."""
    return isinstance(system, DriftlessSystem) and system.n > system.m and not check_rank(system).satisfied


class OscillatingFeedback:
    """The feedback eq. ``S1`` with coefficients from eq. ``Sigma1``.

    Parameters
    ----------
    system:
        A :class:`mjosc.DriftlessSystem` satisfying eq. ``rank`` with first-order brackets.
        When the first-order brackets do not span, the constructor returns a
        :class:`mjosc.theory.second_order_feedback.SecondOrderFeedback` (sampled mode, degree-2 brackets).
    eps:
        Sampling interval (> 0); also the period of the oscillations.
    V:
        Lyapunov function: None (|x|^2/2), a positive definite matrix P (x'Px/2),
        :func:`mjosc.theory.lyapunov.scaled` or a ``LyapunovFunction(value, gradient)``.
    mode:
        ``"sampled"`` (default) or ``"classical"``.
    branch:
        Root of the quadratic: ``"+"``, ``"-"`` or ``"min"``; default ``"min"`` in
        sampled mode (less effort) and ``"+"`` in classical mode (``"min"``
        swaps roots at x1 = 0 on the Brockett integrator and chatters).
    S, frequencies:
        Bracket pairs (0-based) and |k| per pair; defaults as in :func:`mjosc.theory.design.solve_gains`.
    closed_form:
        Use the Brockett closed form (default: when the system is the Brockett integrator).
    bounds, margin, bound_samples:
        Limits (:class:`mjosc.theory.limits.Bound`, functions of x(s), u(s) and, for
        accelerations, du/ds) kept within ``margin`` (default 0.95) x their
        limits by stretching each interval by the smallest s_j >= 1
        (sampled mode; :mod:`mjosc.theory.limits`).  The path is predicted on
        ``bound_samples`` points per interval (default 257).
    """

    def __new__(cls, system=None, *args, **kwargs):
        # Systems whose first-order brackets do not span get the degree-2 design.
        if cls is OscillatingFeedback and kwargs.get("S") is None and _needs_degree_two(system):
            from mjosc.theory.second_order_feedback import SecondOrderFeedback

            cls = SecondOrderFeedback
        return super().__new__(cls)

    def __init__(
        self,
        system: DriftlessSystem,
        eps: float,
        V=None,
        mode: str = "sampled",
        *,
        branch: str | None = None,
        S=None,
        frequencies=None,
        closed_form: bool | None = None,
        bounds=None,
        margin: float = 0.95,
        bound_samples: int = 257,
    ):
        if not isinstance(system, DriftlessSystem):
            raise MjoscError(f"system must be a mjosc.DriftlessSystem, got {type(system).__name__}")
        self.system = system
        self.eps = check_eps(eps)
        self.mode = check_mode(mode)
        self.V = as_lyapunov(V, system.n)
        self.branch = check_branch(branch if branch is not None else DEFAULT_BRANCH[self.mode])
        self.S = validate_pairs(system, S) if S is not None else choose_brackets(system)
        self.frequencies = frequencies
        is_brockett = system.name in ("brockett", "integrator2") and system.n == 3 and system.m == 2
        if closed_form is None:
            closed_form = is_brockett and frequencies is None and self.S == [(0, 1)]
        if closed_form and not is_brockett:
            raise MjoscError("closed_form=True is only available for the Brockett integrator")
        self.closed_form = bool(closed_form)
        self._init_bounds(bounds, margin, bound_samples)
        if self.mode == "sampled":
            check_contraction(self.V, self.eps)
        self._frozen: tuple[int, Gains] | None = None
        self._previous: Gains | None = None  # last classical gains (warm start)

    def _init_bounds(self, bounds, margin, bound_samples) -> None:
        from mjosc.theory.limits import check_bounds, check_margin

        self.bounds = check_bounds(bounds)
        self.margin = check_margin(margin)
        if self.bounds and self.mode != "sampled":
            raise MjoscError("bounds stretch sampling intervals: use mode='sampled'")
        if isinstance(bound_samples, bool) or int(bound_samples) != bound_samples or bound_samples < 3:
            raise MjoscError(f"bound_samples must be an integer >= 3, got {bound_samples!r}")
        self.bound_samples = int(bound_samples)
        self._stretched = None  # (start, length, stretch, gains) of the current stretched interval
        self.last_prediction = None

    @property
    def gamma(self) -> float | None:
        """gamma when V = gamma |x|^2 / 2, else None."""
        return quadratic_gain(self.V)

    def gains(self, x) -> Gains:
        """Solve eq. ``Sigma1`` at x (closed form for the Brockett integrator)."""
        x = as_state(x, self.system.n)
        if self.closed_form:
            return brockett_gains(x, self.eps, branch=self.branch, V=self.V)
        return solve_gains(
            self.system, x, self.eps, self.V, S=self.S, frequencies=self.frequencies, branch=self.branch
        )

    def _classical_gains(self, x) -> Gains:
        """Gains along a classical solution: the general solver follows the root of the
        previous call (Newton from it), so consecutive states keep one continuous root."""
        if self.closed_form or self.branch == "min":
            return self.gains(x)
        x = as_state(x, self.system.n)
        gains = solve_gains(
            self.system, x, self.eps, self.V, S=self.S, frequencies=self.frequencies, branch=self.branch,
            guess=self._previous,
        )
        self._previous = gains
        return gains

    def interval_index(self, t: float) -> int:
        """j with t in [j eps, (j + 1) eps), robust to rounding at the ends."""
        j = math.floor(t / self.eps + 1e-12)
        return max(j, 0)

    def reset(self) -> None:
        """Forget the gains frozen for the current interval and the last classical gains (new run)."""
        self._frozen = None
        self._previous = None
        self._stretched = None

    def control(self, t: float, x) -> np.ndarray:
        """u(t, x) of eq. ``S1``.

        Sampled mode: the gains are computed at the first call inside each
        interval [j eps, (j + 1) eps), from the x passed then (which should be
        x(t_j)), and reused for the rest of the interval.  Classical mode:
        computed from x at every call.
        """
        t = finite_number(t, "t")
        if abs(t) / self.eps > MAX_PHASE_INTERVALS:
            raise MjoscError(f"t = {t:g} is {abs(t) / self.eps:.3g} intervals of eps = {self.eps:g}, more than "
                             f"{MAX_PHASE_INTERVALS:.3g}: the phase 2 pi k t / eps has no digits left; restart the time")
        if self.bounds:
            from mjosc.theory.limits import stretched_control

            return stretched_control(self, t, x)
        if self.mode == "classical":
            gains = self._classical_gains(x)
        else:
            # the frozen gains ignore x inside an interval, so check it here (a NaN
            # state would otherwise pass unnoticed until the next interval)
            x = as_state(x, self.system.n)
            j = self.interval_index(t)
            if self._frozen is None or self._frozen[0] != j:
                self._frozen = (j, self.gains(x))
            gains = self._frozen[1]
        return control_from_gains(t, gains, self.eps, self.system.m)

    def __repr__(self) -> str:
        return (
            f"OscillatingFeedback({self.system.name}, eps={self.eps:g}, mode={self.mode!r}, "
            f"branch={self.branch!r}, S={self.S}, closed_form={self.closed_form})"
        )
