"""The Brockett integrator in closed form (section ``section_Brockett``).

x1' = u1, x2' = u2, x3' = u1 x2 - u2 x1.  Everything the paper computes for it
in closed form lives here:

- :func:`brockett_gains`: the gains of eq. ``Sigma1`` for any gradient,
  v = -(g1, g2), c = v1 x2 - v2 x1 + g3, k = sign c,
  a = v1 +/- sqrt(v1^2 + 2 pi |c| / eps), batched over states;
- :func:`brockett_steering`: the steering lemma (eq. ``controls``), one interval
  from x_start to x_end;
- :func:`brockett_propagate`: the exact state along an interval under held gains
  (its end point is eq. ``x_representation``).
"""

from __future__ import annotations

import math

import numpy as np

from mjosc.checks import positive_number, short_repr
from mjosc.errors import GainsError, MjoscError
from mjosc.theory.design import Gains, check_branch, check_eps, pick_branch
from mjosc.theory.lyapunov import LyapunovFunction
from mjosc.theory.systems import as_state


def brockett_gains(x, eps: float, *, gamma: float = 1.0, branch: str = "+", V: LyapunovFunction | None = None) -> Gains:
    """Closed-form gains for the Brockett integrator (section ``section_Brockett``).

    x may be one state (3,) or a batch (B, 3); the returned arrays then carry
    the batch axis: v (B, 2), a (B, 1), k (B, 1), residual (B,).  With ``V``
    given, its gradient replaces gamma x.  At c = 0 (x3 = 0 for V = gamma|x|^2/2)
    a = 0 and k = 1, as in the paper.
    """
    eps = check_eps(eps)
    check_branch(branch)
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (3,) or x.ndim > 2:
        raise MjoscError(f"Brockett states have shape (3,) or (B, 3), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise MjoscError(f"x must be finite, got {short_repr(x)}")
    if V is None:
        gamma = positive_number(gamma, "gamma")
    return brockett_gains_unchecked(x, eps, branch, V, gamma)


def brockett_gains_unchecked(x: np.ndarray, eps: float, branch: str, V: LyapunovFunction | None,
                             gamma: float = 1.0) -> Gains:
    """:func:`brockett_gains` of inputs already checked (x a finite float array (3,) or (B, 3), eps > 0,
    a known branch): for loops that checked them once (a MuJoCo run's control periods, the twin)."""
    if V is not None:
        with np.errstate(over="ignore", invalid="ignore"):
            grad = np.asarray(V.gradient(x), float)
    else:
        with np.errstate(over="ignore"):
            grad = gamma * x
    if x.ndim == 1:
        gains = _closed_form_gains_one(x, grad, eps, branch)
        if gains is not None:
            return gains
    return _closed_form_gains(x, grad, eps, branch)


def _closed_form_gains_one(x, grad, eps, branch) -> Gains | None:
    """:func:`_closed_form_gains` of one state on Python floats, bitwise the same numbers (the same
    operations in the same order; ``**`` on a numpy scalar is C's pow, as on a float); a sampled loop calls it
    once per interval,
    where numpy's per-call cost on (3,) arrays is most of the time.  None when anything is not finite
    (the array form then raises its GainsError)."""
    x1, x2, x3 = x.tolist()
    g1, g2, g3 = grad.tolist()
    scale = max(1.0, max(abs(x1), abs(x2), abs(x3), abs(g1), abs(g2), abs(g3)))
    if not math.isfinite(scale):
        return None
    xs1, xs2 = x1 / scale, x2 / scale
    v1, v2 = -(g1 / scale), -(g2 / scale)
    cross, third = v1 * xs2 - v2 * xs1, g3 / scale / scale
    c = cross + third
    k = -1 if c < 0 else 1
    drive = 2 * math.pi * abs(c) / eps
    root = math.sqrt(v1**2 + drive)
    if c == 0:
        a = 0.0
    else:  # as pick_branch, on the cancellation-free roots
        plus = v1 + root if v1 >= 0 else drive / (root - v1)
        minus = v1 - root if v1 <= 0 else -drive / (root + v1)
        a = plus if branch == "+" else minus if branch == "-" else (plus if abs(plus) <= abs(minus) else minus)
    row3 = cross - eps / (2 * math.pi * k) * a * (a - 2 * v1) + third
    if scale > 1e150:
        return None  # scale**2 would overflow (Python raises where numpy gives inf)
    v, a, residual = (-(g1 / scale * scale), -(g2 / scale * scale)), a * scale, abs(row3) * scale**2
    if not math.isfinite(v[0] + v[1] + a + residual):
        return None
    return Gains(v=np.array(v), a=np.array([a]), k=np.array([k]), S=[(0, 1)], residual=residual, x=x, eps=eps)


def _closed_form_gains(x, grad, eps, branch) -> Gains:
    """The closed form on scaled quantities, so that large finite states neither overflow nor give NaN.

    With s = max(1, |x|_inf, |grad|_inf) the products are formed on x / s and
    grad / s: v and a scale by s, c and the residual by s^2.  Gains or a
    residual that still are not finite (|x| beyond about 1e150) raise GainsError.
    (Array methods and shared terms: a sampled loop calls this once per interval.)
    """
    # one errstate for the block: a zero divisor is possible only in the cancellation-free roots
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        scale = np.maximum(1.0, np.maximum(np.abs(x).max(axis=-1), np.abs(grad).max(axis=-1)))
        xs, gs = x / scale[..., None], grad / scale[..., None]
        v1, v2 = -gs[..., 0], -gs[..., 1]
        # c / s^2; the gradient's third component scales like the state, hence one more 1/s
        cross, third = v1 * xs[..., 1] - v2 * xs[..., 0], gs[..., 2] / scale
        c = cross + third
        k = np.where(c < 0, -1, 1)
        drive = 2 * np.pi * np.abs(c) / eps
        root = np.sqrt(v1**2 + drive)
        # v1 +/- root without cancellation: the root of small |a| is drive / (v1 -/+ root)
        plus = np.where(v1 >= 0, v1 + root, drive / (root - v1))
        minus = np.where(v1 <= 0, v1 - root, -drive / (root + v1))
        a = np.where(c == 0, 0.0, pick_branch(plus, minus, branch))
        # residual of the x3 row of eq. Sigma1 (the x1, x2 rows hold exactly), divided by s^2
        row3 = cross - eps / (2 * np.pi * k) * a * (a - 2 * v1) + third
        v = -(gs[..., :2] * scale[..., None])  # (v1, v2) * s
        a = a * scale
        residual = np.abs(row3) * scale**2
    if not (np.isfinite(v).all() and np.isfinite(a).all() and np.isfinite(residual).all()):
        raise GainsError(
            f"the gains of Sigma1 at x = {short_repr(x)}, eps = {eps:g} are not finite in float64 "
            f"(largest |x| component {float(np.max(np.abs(x))):.3g}); scale the state down "
            "(the closed form holds up to about |x| = 1e150)",
            x=x, eps=eps, residual=float(np.max(residual)) if np.size(residual) else float("nan"),
        )
    return Gains(
        v=v, a=a[..., None], k=k[..., None].astype(int), S=[(0, 1)],
        residual=residual if x.ndim == 2 else float(residual), x=x, eps=eps,
    )


def brockett_steering(x_start, x_end, eps: float, *, k: int | None = None, branch: str = "+") -> Gains:
    """Open-loop controls eq. ``controls`` taking x_start to x_end in exactly eps (the steering lemma).

    v = (x_end - x_start)[:2] / eps and
    a = v1 +/- sqrt((x1' - x1)^2 + 2 pi k D) / eps, D = x3 - x3' + x1' x2 - x1 x2'.
    k defaults to sign D (1 when D = 0), which makes the square root real.
    """
    eps = check_eps(eps)
    check_branch(branch)
    x0 = as_state(x_start, 3, name="x_start")
    x1 = as_state(x_end, 3, name="x_end")
    d1 = x1[0] - x0[0]
    D = x0[2] - x1[2] + x1[0] * x0[1] - x0[0] * x1[1]
    if k is None:
        k = -1 if D < 0 else 1
    if int(k) != k or k == 0:
        raise MjoscError(f"k must be a non-zero integer, got {k!r}")
    k = int(k)
    disc = d1**2 + 2 * np.pi * k * D
    if disc < 0:
        raise MjoscError(
            f"with k = {k} the steering lemma's square root is of {disc:.6g} < 0; use k with the sign of D = {D:.6g}"
        )
    v = np.array([d1, x1[1] - x0[1]]) / eps
    root = math.sqrt(disc) / eps
    candidates = {"+": v[0] + root, "-": v[0] - root}
    a = candidates[branch] if branch != "min" else min(candidates.values(), key=abs)
    return Gains(v=v, a=np.array([a]), k=np.array([k]), S=[(0, 1)], residual=0.0, x=x0, eps=eps)


def brockett_propagate(x_start, gains: Gains, eps: float, s):
    """Exact Brockett state at offsets s (0 <= s <= eps) from an interval start.

    x_start (..., 3) is the state at the interval start t_j = j eps, ``gains``
    the (possibly batched) closed-loop or open-loop coefficients held over the
    interval.  Because every k is an integer the phase of eq. ``S1`` restarts at
    each t_j, so the path is the same elementary function on every interval:
    with w = 2 pi k / eps, C = cos ws, Sn = sin ws and q = a / w,

    x1 = y1 + v1 s + q Sn,   x2 = y2 + v2 s + q (1 - C),
    x3 = y3 + (v1 y2 - v2 y1) s + q [v1 s (1 + C) + v2 s Sn + y2 Sn - y1 (1 - C)
         - 2 (v1 Sn + v2 (1 - C)) / w + a (Sn / w - s)],

    which at s = eps is eq. ``x_representation``.
    Returns (..., 3) for scalar s and (..., T, 3) for s of shape (T,).
    """
    y = np.asarray(x_start, float)
    scalar = np.ndim(s) == 0
    s = np.atleast_1d(np.asarray(s, float))
    v = np.asarray(gains.v, float)
    a = np.asarray(gains.a, float)[..., 0:1]  # (..., 1) broadcasts over T
    k = np.asarray(gains.k, float)[..., 0:1]
    w = 2 * np.pi * k / eps
    ws = w * s
    out = brockett_path(y[..., 0:1], y[..., 1:2], y[..., 2:3], v[..., 0:1], v[..., 1:2], a, w,
                         np.cos(ws), np.sin(ws), s)
    return out[..., 0, :] if scalar else out


def brockett_path(y1, y2, y3, v1, v2, a, w, C, Sn, s):
    q = a / w
    one_minus_C = 1 - C
    x1 = y1 + v1 * s + q * Sn
    x2 = y2 + v2 * s + q * one_minus_C
    x3 = y3 + (v1 * y2 - v2 * y1) * s + q * (
        v1 * s * (1 + C) + v2 * s * Sn + y2 * Sn - y1 * one_minus_C
        - 2 * (v1 * Sn + v2 * one_minus_C) / w + a * (Sn / w - s)
    )
    return np.stack([x1, x2, x3], axis=-1)
