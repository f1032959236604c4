"""Gains of the oscillating feedback: solutions (v, a, k) of eq. ``Sigma1``.

For a state x and eps > 0, eq. ``Sigma1`` asks for v (m numbers), a and
non-resonant integer frequencies k (one each per pair of S) such that one
interval of the control eq. ``S1`` moves x to x - eps grad V(x) up to the
Volterra remainder.

General route (:func:`solve_gains`): the proof's reformulation
eq. ``alg_sys_symbolic``, xi = Phi(x) - G_x(xi) with Phi = -A(x)^{-1} grad V and
|k| = 1..n-m (eq. ``solutions``), iterated to a fixed point and then polished
by Newton's method on eq. ``Sigma1`` itself in the smooth unknowns (v, a) with
k fixed.  A solution is accepted only when eq. ``Sigma1``'s two sides agree to
``tol``; otherwise :class:`~mjosc.errors.GainsError` is raised.

Brockett integrator (:func:`brockett_gains`): the closed form of section
``section_Brockett``, for any gradient:
v = -(g1, g2), c = v1 x2 - v2 x1 + g3, k = sign c,
a = v1 +/- sqrt(v1^2 + 2 pi |c| / eps); with V = gamma |x|^2/2 this is
v = -gamma (x1, x2), k = sign x3, a = -gamma x1 +/- sqrt(gamma^2 x1^2 + 2 pi gamma |x3| / eps).

Branches ("which root of the quadratic"): ``"+"`` takes a >= 0, ``"-"`` a <= 0,
``"min"`` the root of smaller |a|.  "min" needs about 3x less control effort
from (1, 1, 1) in sampled mode, but on the Brockett integrator it swaps roots
when x1 changes sign, so under classical (continuously re-evaluated) feedback
the amplitude jumps at x1 = 0 and the loop chatters.  Defaults:
``"min"`` for sampled feedback, ``"+"`` for classical (see
:class:`mjosc.theory.feedback.OscillatingFeedback`).
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from mjosc.checks import choice, positive_number, short_repr
from mjosc.errors import ConditioningWarning, GainsError, MjoscError
from mjosc.theory.lie import all_pairs, lie_bracket
from mjosc.theory.lyapunov import LyapunovFunction, as_lyapunov
from mjosc.theory.systems import DriftlessSystem, as_state

BRANCHES = ("+", "-", "min")


@dataclass
class Gains:
    """Coefficients of eq. ``S1`` on one interval.

    v: (m,) constant part; a: (|S|,) amplitudes; k: (|S|,) integer frequencies;
    S: 0-based pairs (j, l) in the order of a and k; residual: norm of the
    difference of eq. ``Sigma1``'s two sides.  For batched Brockett gains the
    arrays carry a leading batch axis.
    """

    v: np.ndarray
    a: np.ndarray
    k: np.ndarray
    S: list
    residual: float | np.ndarray = 0.0
    x: np.ndarray | None = field(default=None, repr=False)
    eps: float | None = None

    def as_dict(self) -> dict:
        return {
            "v": np.asarray(self.v).tolist(),
            "a": np.asarray(self.a).tolist(),
            "k": np.asarray(self.k).tolist(),
            "S": [list(p) for p in self.S],
            "residual": np.asarray(self.residual).tolist(),
        }


def check_branch(branch: str) -> str:
    return choice(branch, BRANCHES, "branch")


def pick_branch(plus, minus, branch: str, *, tie_to_minus: bool = False):
    """The root a branch names: "+" the larger root, "-" the smaller, "min" the one of smaller |a| (elementwise).

    Where both have the same |a|, "min" takes ``plus`` (or ``minus`` with ``tie_to_minus``).
    """
    if branch == "+":
        return plus
    if branch == "-":
        return minus
    if tie_to_minus:
        return np.where(np.abs(minus) <= np.abs(plus), minus, plus)
    return np.where(np.abs(plus) <= np.abs(minus), plus, minus)


def check_eps(eps) -> float:
    return positive_number(eps, "eps")


def default_frequencies(count: int) -> np.ndarray:
    """|k| = 1, 2, ..., |S|: the choice of eq. ``solutions``, non-resonant (eq. ``nonres``)."""
    return np.arange(1, count + 1)


def check_frequencies(frequencies, count: int) -> np.ndarray:
    k = np.asarray(frequencies)
    if k.shape != (count,):
        raise MjoscError(f"frequencies must be {count} integers, one per pair of S, got {k.tolist()}")
    if not np.all(np.isfinite(k.astype(float))) or not np.all(k == np.round(k)) or np.any(k == 0):
        raise MjoscError(f"frequencies must be non-zero integers, got {k.tolist()}")
    k = np.abs(k.astype(int))
    if len(set(k.tolist())) != count:
        raise MjoscError(f"frequencies must be non-resonant (all |k| distinct, eq. nonres), got {k.tolist()}")
    return k


# -- eq. Sigma1 -------------------------------------------------------------

class _Geometry:
    """Fields, Jacobians and brackets at one x, as arrays, computed once per solve."""

    def __init__(self, system: DriftlessSystem, x: np.ndarray, S):
        self.m = m = system.m
        self.S = list(S)
        self.F = system.field_matrix(x)  # (n, m)
        self.J = [system.jacobian(i, x) for i in range(m)]
        self.pairs = all_pairs(m)
        self.brackets = {p: lie_bracket(system, *p, x) for p in self.pairs}
        n = self.F.shape[0]
        # second[i, j] = (df_j/dx) f_i, flattened over (i, j) for the quadratic term
        self.second = np.einsum("jab,bi->ija", np.array(self.J), self.F)  # (m, m, n)
        self.second_flat = self.second.reshape(m * m, n).T  # (n, m*m)
        self.second_sym = self.second + self.second.transpose(1, 0, 2)  # for the Jacobian
        self.B_S = np.column_stack([self.brackets[p] for p in self.S]) if self.S else np.zeros((n, 0))
        self.B_all = np.column_stack([self.brackets[p] for p in self.pairs]) if self.pairs else np.zeros((n, 0))
        self.I = np.array([i for i, _ in self.pairs], int)
        self.Jx = np.array([j for _, j in self.pairs], int)
        # R[i, s] = 1 when the pair s of S has second index i: r = R (a / k)
        self.R = np.zeros((m, len(self.S)))
        for s_index, (_, l) in enumerate(self.S):
            self.R[l, s_index] = 1.0
        self.A = np.column_stack([self.F, self.B_S])


def sigma1_lhs(geometry: _Geometry, eps: float, v, a, k) -> np.ndarray:
    """Left-hand side of eq. ``Sigma1`` for coefficients (v, a, k).

    F v + eps/(4 pi) sum_S a^2/k [f_j, f_l] + eps/2 sum_ij v_i v_j (df_j/dx) f_i
    + eps/(2 pi) sum_{i<j} (v_j r_i - v_i r_j) [f_i, f_j],  r_i = sum_{(q, i) in S} a_qi / k_qi.
    """
    g = geometry
    v = np.asarray(v, float)
    a = np.asarray(a, float)
    k = np.asarray(k, float)
    r = g.R @ (a / k)
    coeff = v[g.Jx] * r[g.I] - v[g.I] * r[g.Jx]
    return (
        g.F @ v
        + eps / (4 * np.pi) * (g.B_S @ (a * a / k))
        + 0.5 * eps * (g.second_flat @ np.outer(v, v).ravel())
        + eps / (2 * np.pi) * (g.B_all @ coeff)
    )


def sigma1_jacobian(geometry: _Geometry, eps: float, v, a, k) -> np.ndarray:
    """d LHS(Sigma1) / d(v, a) at fixed k, shape (n, m + |S|) (the LHS is quadratic)."""
    g = geometry
    v = np.asarray(v, float)
    a = np.asarray(a, float)
    k = np.asarray(k, float)
    m, p = g.m, len(a)
    r = g.R @ (a / k)
    # d coeff / d v and d coeff / d a for coeff_pair = v_J r_I - v_I r_J
    dcoeff_dv = np.zeros((len(g.pairs), m))
    rows = np.arange(len(g.pairs))
    dcoeff_dv[rows, g.Jx] += r[g.I]
    dcoeff_dv[rows, g.I] -= r[g.Jx]
    dcoeff_da = (v[g.Jx, None] * g.R[g.I] - v[g.I, None] * g.R[g.Jx]) / k[None, :] if p else np.zeros((len(g.pairs), 0))
    dv = g.F + 0.5 * eps * np.einsum("j,qja->aq", v, g.second_sym) + eps / (2 * np.pi) * (g.B_all @ dcoeff_dv)
    da = eps / (2 * np.pi) * g.B_S * (a / k)[None, :] + eps / (2 * np.pi) * (g.B_all @ dcoeff_da)
    return np.hstack([dv, da])


def sigma1_residual(system: DriftlessSystem, x, eps: float, gains: Gains, V=None) -> float:
    """|LHS(Sigma1) + grad V(x)| for given gains."""
    x = as_state(x, system.n)
    V = as_lyapunov(V, system.n)
    geometry = _Geometry(system, x, gains.S)
    return float(np.linalg.norm(sigma1_lhs(geometry, eps, gains.v, gains.a, gains.k) + V.gradient(x)))


def _amplitudes_from_w(w, kbar, eps, signs, k_signs=None):
    """eq. ``solutions``: w = eps a^2 / (4 pi k) -> k = kbar sign w, a = sign * sqrt(4 pi kbar |w| / eps).

    With ``k_signs`` given the signs of k are held fixed instead of following w.
    """
    k = np.where(w >= 0, kbar, -kbar) if k_signs is None else kbar * k_signs
    a = signs * np.sqrt(4 * np.pi * kbar * np.abs(w) / eps)
    return a, k


def _solve_one(geometry, grad, eps, kbar, signs, tol, k_signs=None, max_iter=200):
    """Fixed point of eq. ``alg_sys_symbolic`` for one choice of signs of a, then Newton on (v, a)."""
    m = geometry.m
    A = geometry.A
    try:
        inverse = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        return None
    xi = -inverse @ grad  # Phi(x)
    for _ in range(max_iter):
        v, w = xi[:m], xi[m:]
        a, k = _amplitudes_from_w(w, kbar, eps, signs, k_signs)
        # The quadratic part of Sigma1 that is not the linear A [v; w] term.
        nonlinear = sigma1_lhs(geometry, eps, v, a, k) - A @ np.concatenate([v, eps * a**2 / (4 * np.pi * k)])
        new = -inverse @ (grad + nonlinear)
        if not np.all(np.isfinite(new)):
            return None
        converged = np.linalg.norm(new - xi) <= 1e-15 * (1 + np.linalg.norm(xi))
        xi = new
        if converged:
            break
    v, w = xi[:m], xi[m:]
    a, k = _amplitudes_from_w(w, kbar, eps, signs, k_signs)

    def equations(z):
        return sigma1_lhs(geometry, eps, z[:m], z[m:], k) + grad

    def jacobian(z):
        return sigma1_jacobian(geometry, eps, z[:m], z[m:], k)

    z0 = np.concatenate([v, a])
    best = z0
    best_res = np.linalg.norm(equations(z0))
    if best_res > tol:
        for z_start in (z0, np.concatenate([v, a + 1e-3 * signs])):
            sol = optimize.root(equations, z_start, jac=jacobian, method="hybr", options={"xtol": 1e-13})
            res = np.linalg.norm(equations(sol.x))
            if np.all(np.isfinite(sol.x)) and res < best_res:
                best, best_res = sol.x, res
            if best_res <= tol:
                break
    return best[:m], best[m:], k, best_res


def _newton_from(geometry, grad, eps, guess: Gains):
    """Newton (hybr) on eq. ``Sigma1`` in (v, a) with k held at the guess's."""
    m = geometry.m
    k = np.asarray(guess.k, float)

    def equations(z):
        return sigma1_lhs(geometry, eps, z[:m], z[m:], k) + grad

    def jacobian(z):
        return sigma1_jacobian(geometry, eps, z[:m], z[m:], k)

    # Plain Newton: from a nearby solution it converges quadratically in a few steps.
    z = np.concatenate([np.asarray(guess.v, float), np.asarray(guess.a, float)])
    residual = equations(z)
    res = float(np.linalg.norm(residual))
    for _ in range(12):
        if res <= 1e-14 * (1.0 + float(np.linalg.norm(grad))):
            break
        try:
            step = np.linalg.solve(jacobian(z), residual)
        except np.linalg.LinAlgError:
            return None
        z = z - step
        residual = equations(z)
        new_res = float(np.linalg.norm(residual))
        if not np.isfinite(new_res) or new_res >= res:
            res = min(res, new_res) if np.isfinite(new_res) else res
            break
        res = new_res
    if not np.all(np.isfinite(z)):
        return None
    return z[:m], z[m:], float(np.linalg.norm(equations(z)))


# cond(A(x)) above which the gains are refused (about 12 of 16 digits lost in the
# linear solve), and above which a ConditioningWarning gives the number; the
# amplitudes grow like sqrt(cond).
SINGULAR_CONDITION = 1e12
WARN_CONDITION = 1e6


def check_conditioning(system, geometry, x, eps, S) -> float:
    """cond(A(x)) of A = (fields, brackets of S); GainsError when singular, a warning when near it."""
    if not (np.all(np.isfinite(geometry.A)) and np.all(np.isfinite(geometry.second_flat))):
        system.check_fields_at(x)  # names the field; brackets from finite fields may still overflow
        raise GainsError(f"the fields' brackets are not finite at x = {short_repr(x)}; choose a state inside the domain",
                         x=x, eps=eps, residual=float("inf"))
    singular_values = np.linalg.svd(geometry.A, compute_uv=False)
    rank_tol = singular_values.max(initial=0.0) * max(geometry.A.shape) * np.finfo(float).eps
    smallest = singular_values.min() if len(singular_values) >= system.n else 0.0
    condition = singular_values.max() / smallest if smallest > rank_tol else math.inf
    if condition > SINGULAR_CONDITION:
        raise GainsError(
            f"A(x) is singular at x = {short_repr(x)} with S = {S} (condition number {condition:.3g}): the rank "
            "condition fails there; choose other pairs S or a state away from it",
            x=x, eps=eps, residual=float("inf"),
        )
    if condition > WARN_CONDITION:
        warnings.warn(
            f"A(x) is nearly singular at x = {short_repr(x)} with S = {S} (condition number {condition:.0e}): "
            "the gains grow like its square root; move away from the singular set",
            ConditioningWarning, stacklevel=3,
        )
    return condition


@np.errstate(over="ignore", invalid="ignore")  # an overflow ends as GainsError, not as noise
def solve_gains(
    system: DriftlessSystem,
    x,
    eps: float,
    V=None,
    *,
    S=None,
    frequencies=None,
    branch: str = "+",
    tol: float = 1e-10,
    guess: Gains | None = None,
) -> Gains:
    """Solve eq. ``Sigma1`` for (v, a, k) at x.

    Parameters
    ----------
    system, x, eps:
        The system, the state and the sampling interval (eps > 0).
    V:
        Lyapunov function (default |x|^2/2); see :func:`mjosc.theory.lyapunov.as_lyapunov`.
    S:
        0-based pairs (j, l); default :func:`mjosc.theory.lie.choose_brackets`.
    frequencies:
        |k| for each pair, distinct positive integers (default 1..|S|).
    branch:
        ``"+"`` (all a >= 0), ``"-"`` (all a <= 0) or ``"min"`` (smallest |a|
        over all sign patterns, for |S| <= 4).
    tol:
        Largest accepted residual, relative to max(1, |grad V(x)|).
    guess:
        A solution at a nearby state (branch "+" or "-"): Newton's method starts
        from it with its k, which follows one root continuously along a
        trajectory and is much cheaper than the full search; when it fails (or
        leaves the branch) the full search runs.

    Raises GainsError (carrying x, eps and the residual reached) when no
    solution is found.
    """
    from mjosc.theory.lie import choose_brackets, validate_pairs

    x = as_state(x, system.n)
    eps = check_eps(eps)
    check_branch(branch)
    V = as_lyapunov(V, system.n)
    S = validate_pairs(system, S) if S is not None else choose_brackets(system)
    kbar = default_frequencies(len(S)) if frequencies is None else check_frequencies(frequencies, len(S))
    grad = np.asarray(V.gradient(x), float)
    scale = max(1.0, float(np.linalg.norm(grad)))
    if not (np.all(np.isfinite(grad)) and math.isfinite(scale)):
        raise GainsError(f"grad V is not finite in float64 at x = {short_repr(x)}; scale the state down",
                         x=x, eps=eps, residual=float("inf"))
    geometry = _Geometry(system, x, S)
    check_conditioning(system, geometry, x, eps, S)
    if guess is not None and branch != "min" and list(guess.S) == list(S):
        warm = _newton_from(geometry, grad, eps, guess)
        if warm is not None:
            v, a, res = warm
            if res <= tol * scale and np.all((1.0 if branch == "+" else -1.0) * a >= -1e-12):
                return Gains(v=v, a=a, k=np.asarray(guess.k, int).copy(), S=S, residual=float(res), x=x, eps=eps)
    if branch == "min" and len(S) <= 4:
        patterns = [np.array(p, float) for p in itertools.product((1.0, -1.0), repeat=len(S))]
    elif branch == "-":
        patterns = [-np.ones(len(S))]
    else:
        patterns = [np.ones(len(S))]
    found = []
    best_res = np.inf
    # k's signs follow the fixed point first; when that fails for a pattern of
    # a's signs, every sign pattern of k is tried (|S| <= 4).
    k_patterns = [None]
    if len(S) <= 4:
        k_patterns += [np.array(p, float) for p in itertools.product((1.0, -1.0), repeat=len(S))]
    for signs in patterns:
        for k_signs in k_patterns:
            result = _solve_one(geometry, grad, eps, kbar, signs, tol * scale, k_signs)
            if result is None:
                continue
            v, a, k, res = result
            best_res = min(best_res, res)
            if res <= tol * scale and (branch == "min" or np.all(signs * a >= -1e-12)):
                found.append((float(np.linalg.norm(a)), v, a, k, res))
                break
    if not found:
        raise GainsError(
            f"no solution of Sigma1 found at x = {x.tolist()}, eps = {eps:g} (best residual {best_res:.3g}); "
            "try a smaller eps or a state closer to the origin",
            x=x, eps=eps, residual=float(best_res),
        )
    _, v, a, k, res = min(found, key=lambda item: item[0])
    return Gains(v=v, a=a, k=np.asarray(k, int), S=S, residual=float(res), x=x, eps=eps)
