"""Interval controls of the Brockett integrator as trigonometric polynomials, solved exactly.

On one interval [0, eps] (theta = 2 pi tau / eps) a control

    u_i(tau) = c_i + sum_{n >= 1} (A_in cos n theta + B_in sin n theta)

moves the Brockett integrator x1' = u1, x2' = u2, x3' = u1 x2 - u2 x1 from y to

    x1 = y1 + eps c1,  x2 = y2 + eps c2,
    x3 = y3 + eps (c1 y2 - c2 y1)
         + eps^2 / pi sum_n [c1 B_2n - c2 B_1n + (B_1n A_2n - A_1n B_2n) / 2] / n,

exactly: the system is nilpotent and the last sum is the signed area swept by
(U1, U2) = the integrals of u (derivation in docs/limits.md).  The endpoint is
therefore a quadratic form in the coefficients, whatever the basis.

The *windowed* family used for acceleration limits is eq. ``S1`` under an
envelope,

    u(tau) = W_p(theta) [v + a (cos k theta e1 + sin k theta e2)],
    W_p = (1 - cos^2p(theta / 2)) / (1 - binom(2p, p) / 4^p)     (mean 1),

which vanishes with its p - 1 first derivatives at both ends of every
interval, so the control is continuous at the sampling instants and starts
from rest.  p = 0 (W = 1) is eq. ``S1`` itself.  With the wanted end point
given, c fixes v linearly and the x3 row is one quadratic in a
(:func:`windowed_steering`): the interval lands exactly where asked, e.g. at
(1 - gamma eps) x.

:class:`IntervalControl` holds the complex Fourier coefficients and evaluates
u, du/dtau, the exact path (closed form, any tau) and the end point; its
:meth:`IntervalControl.stretched` is the time scaling u(t) -> u(t / s) / s,
which traverses the same path s times slower.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from mjosc.theory.design import check_branch, check_eps, pick_branch
from mjosc.errors import MjoscError
from mjosc.theory.systems import as_state

__all__ = ["IntervalControl", "window_coefficients", "windowed_steering", "steer_batch", "check_window"]


def check_window(window) -> int:
    """The window order p: a non-negative integer (0 = eq. S1, no window)."""
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 0 or window > 32:
        raise MjoscError(f"window must be an integer order 0..32 (0 = eq. S1, 1 = sin^2), got {window!r}")
    return int(window)


def window_coefficients(window: int) -> np.ndarray:
    """Complex Fourier coefficients W_n, n = -p..p, of the mean-one window W_p (real and even).

    cos^2p(theta/2) = ((1 + cos theta) / 2)^p = 4^-p sum_j binom(2p, j) e^{i (j - p) theta}.
    """
    p = check_window(window)
    if p == 0:
        return np.ones(1, complex)
    binomials = np.array([math.comb(2 * p, j) for j in range(2 * p + 1)], float) / 4.0**p
    coefficients = -binomials
    coefficients[p] += 1.0
    return (coefficients / coefficients[p]).astype(complex)


def _multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Product of trigonometric polynomials: convolution of centred coefficient arrays (last axis)."""
    out = np.zeros(np.broadcast_shapes(a.shape[:-1], b.shape[:-1]) + (a.shape[-1] + b.shape[-1] - 1,), complex)
    for n in range(a.shape[-1]):
        out[..., n:n + b.shape[-1]] += a[..., n:n + 1] * b
    return out


def _pad(a: np.ndarray, length: int) -> np.ndarray:
    extra = (length - a.shape[-1]) // 2
    return np.pad(a, [(0, 0)] * (a.ndim - 1) + [(extra, extra)])


def _antiderivative(coefficients: np.ndarray, omega: float):
    """int_0^tau sum_n C_n e^{i n theta} = C_0 tau + D(tau); returns (C_0, coefficients of D), D(0) = 0."""
    half = coefficients.shape[-1] // 2
    n = np.arange(-half, half + 1)
    safe = np.where(n == 0, 1, n)
    periodic = np.where(n == 0, 0.0, coefficients / (1j * safe * omega))
    periodic[..., half] = -periodic.sum(axis=-1)
    return coefficients[..., half], periodic


def _phases(omega: float, tau: np.ndarray, count: int) -> np.ndarray:
    """[cos n omega tau; sin n omega tau] for n = 0..count-1: (2 count, T), shared by the evaluations on one grid."""
    angles = omega * np.outer(np.arange(count), tau)
    return np.concatenate([np.cos(angles), np.sin(angles)])


def _evaluate(coefficients: np.ndarray, phases: np.ndarray) -> np.ndarray:
    """Real values on the grid of ``phases`` of centred Hermitian coefficients (..., Q): (..., T).

    u real means C_-n = conj(C_n), so u = C_0 + 2 sum_{n >= 1} (Re C_n cos n theta - Im C_n sin n theta).
    """
    half = coefficients.shape[-1] // 2
    count = phases.shape[0] // 2
    weights = np.full(half + 1, 2.0)
    weights[0] = 1.0
    upper = coefficients[..., half:] * weights
    real = np.concatenate([upper.real, -upper.imag], axis=-1).reshape(-1, 2 * (half + 1))
    basis = np.concatenate([phases[:half + 1], phases[count:count + half + 1]])
    return (real @ basis).reshape(coefficients.shape[:-1] + (phases.shape[1],))


@dataclass
class IntervalControl:
    """A control on one interval [0, eps]: u(tau) = sum_n Z[..., :, n] e^{i n 2 pi tau / eps}.

    ``coefficients`` (..., 2, 2N+1) complex, centred (index N is the mean),
    Hermitian so that u is real; leading axes batch several controls.  The
    design that produced it (v, a, k, window, branch) is kept for reports.
    """

    coefficients: np.ndarray
    eps: float
    design: dict = field(default_factory=dict)

    @property
    def omega(self) -> float:
        return 2.0 * np.pi / self.eps

    def __call__(self, tau) -> np.ndarray:
        """u at offsets tau from the interval start: (..., T, 2), or (..., 2) for scalar tau."""
        return self._values(self.coefficients, tau)

    def rate(self, tau) -> np.ndarray:
        """du/dtau at the offsets tau (same shapes as the call)."""
        half = self.coefficients.shape[-1] // 2
        n = np.arange(-half, half + 1)
        return self._values(self.coefficients * (1j * n * self.omega), tau)

    def _values(self, coefficients, tau):
        scalar = np.ndim(tau) == 0
        tau = np.atleast_1d(np.asarray(tau, float))
        phases = _phases(self.omega, tau, coefficients.shape[-1] // 2 + 1)
        out = np.moveaxis(_evaluate(coefficients, phases), -2, -1)
        return out[..., 0, :] if scalar else out

    def stretched(self, s: float) -> "IntervalControl":
        """The time-scaled control u(t / s) / s on [0, s eps]: the same path, s times slower."""
        return IntervalControl(self.coefficients / s, self.eps * s, dict(self.design, stretch=s))

    def mean(self) -> np.ndarray:
        """c = the mean of u over the interval, (..., 2)."""
        return np.real(self.coefficients[..., self.coefficients.shape[-1] // 2])

    def area(self) -> np.ndarray:
        """int_0^eps (u1 U2 - u2 U1) dtau, U = int u: the real-coefficient formula of the module docstring."""
        half = self.coefficients.shape[-1] // 2
        Z = self.coefficients[..., half + 1:]  # n >= 1: Z_n = (A_n - i B_n) / 2
        A, B = 2 * np.real(Z), -2 * np.imag(Z)
        c = self.mean()
        n = np.arange(1, half + 1)
        terms = c[..., 0:1] * B[..., 1, :] - c[..., 1:2] * B[..., 0, :] \
            + 0.5 * (B[..., 0, :] * A[..., 1, :] - A[..., 0, :] * B[..., 1, :])
        return self.eps**2 / np.pi * np.sum(terms / n, axis=-1)

    def endpoint(self, x_start) -> np.ndarray:
        """The exact Brockett state at tau = eps from x_start (..., 3)."""
        y = np.asarray(x_start, float)
        c = self.mean()
        return np.stack([
            y[..., 0] + self.eps * c[..., 0],
            y[..., 1] + self.eps * c[..., 1],
            y[..., 2] + self.eps * (c[..., 0] * y[..., 1] - c[..., 1] * y[..., 0]) + self.area(),
        ], axis=-1)

    def path(self, x_start, tau) -> np.ndarray:
        """The exact Brockett states at offsets tau (T,) from x_start (..., 3): (..., T, 3), closed form.

        With U_i = c_i tau + Ut_i (Ut periodic), u = c + ut:
        u1 U2 - u2 U1 = F + tau r, F = c1 Ut2 - c2 Ut1 + ut1 Ut2 - ut2 Ut1, r = c2 ut1 - c1 ut2, and
        int_0^tau s r = tau R(tau) - int_0^tau R with R = int_0^tau r: all trigonometric polynomials.
        """
        y = np.asarray(x_start, float)
        tau = np.atleast_1d(np.asarray(tau, float))
        omega, Z = self.omega, self.coefficients
        half = Z.shape[-1] // 2
        mean, U_periodic = _antiderivative(Z, omega)  # (..., 2), (..., 2, Q)
        oscillating = Z.copy()
        oscillating[..., half] = 0.0
        c1, c2 = mean[..., 0:1], mean[..., 1:2]
        length = 2 * Z.shape[-1] - 1
        F = _pad(c1 * U_periodic[..., 1, :] - c2 * U_periodic[..., 0, :], length) \
            + _multiply(oscillating[..., 0, :], U_periodic[..., 1, :]) \
            - _multiply(oscillating[..., 1, :], U_periodic[..., 0, :])
        r = c2 * oscillating[..., 0, :] - c1 * oscillating[..., 1, :]
        F0, F_periodic = _antiderivative(F, omega)
        _, R_periodic = _antiderivative(r, omega)  # r has zero mean
        R0, RR_periodic = _antiderivative(R_periodic, omega)
        rate = np.real(F0 - R0)[..., None]
        phases = _phases(omega, tau, F.shape[-1] // 2 + 1)
        area = rate * tau + _evaluate(F_periodic, phases) \
            + tau * _evaluate(R_periodic, phases) - _evaluate(RR_periodic, phases)
        U = np.real(mean)[..., None] * tau + _evaluate(U_periodic, phases)  # (..., 2, T)
        y1, y2, y3 = (y[..., i:i + 1] for i in range(3))
        return np.stack([y1 + U[..., 0, :], y2 + U[..., 1, :], y3 + y2 * U[..., 0, :] - y1 * U[..., 1, :] + area],
                        axis=-1)


def _basis(window_coeffs: np.ndarray, k: int):
    """Coefficient arrays (3, 2, Q) of the basis controls (W, 0), (0, W) and W (cos k theta, sin k theta)."""
    p, K = window_coeffs.shape[0] // 2, abs(k)
    cos_k = np.zeros(2 * K + 1, complex)  # n = -K..K
    sin_k = np.zeros(2 * K + 1, complex)
    cos_k[0] = cos_k[-1] = 0.5
    sin_k[-1], sin_k[0] = np.sign(k) / 2j, -np.sign(k) / 2j
    W = _pad(window_coeffs[None], 2 * (p + K) + 1)[0]
    zero = np.zeros_like(W)
    oscillation = [_multiply(window_coeffs, cos_k), _multiply(window_coeffs, sin_k)]
    return np.array([[W, zero], [zero, W], oscillation])


@functools.lru_cache(maxsize=256)
def _forms(window: int, k: int):
    """The basis (3, 2, Q), the area form M (3, 3) at eps = 1 (L = q' M q eps^2) and m = mean(W cos k theta)."""
    basis = _basis(window_coefficients(window), k)
    basis.setflags(write=False)
    area = lambda coefficients: float(IntervalControl(coefficients, 1.0).area())  # noqa: E731
    M = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            M[i, j] = 0.25 * (area(basis[i] + basis[j]) - area(basis[i] - basis[j]))  # polarization
    M.setflags(write=False)
    m = float(np.real(basis[2, 0, basis.shape[-1] // 2]))
    return basis, M, m


def _roots(M, m, c, D, eps, branch):
    """Amplitudes a (B,) solving alpha a^2 + beta a + delta = 0 (NaN where complex), for one k, and the sign of
    alpha delta (B,), taken from the factors' signs: the product underflows to 0 for a subnormal D."""
    d = np.array([-m, 0.0, 1.0])
    q0 = np.stack([c[:, 0], c[:, 1], np.zeros(len(c))], axis=-1)
    alpha = eps**2 * (d @ M @ d)
    beta = 2 * eps**2 * (q0 @ (M @ d))
    delta = eps**2 * np.einsum("bi,ij,bj->b", q0, M, q0) - D
    discriminant = beta * beta - 4.0 * alpha * delta
    root = np.sqrt(np.where(discriminant >= 0, discriminant, np.nan))
    low, high = np.sort(np.stack([(-beta + root) / (2 * alpha), (-beta - root) / (2 * alpha)]), axis=0)
    a = np.where(delta == 0, 0.0, pick_branch(high, low, branch, tie_to_minus=True))  # a = 0 as eq. S1: no area needed
    return a, np.sign(alpha) * np.sign(delta)


def steer_batch(x_start, x_end, eps: float, *, window: int = 1, frequency: int = 1, k_sign=None,
                branch: str = "+"):
    """Vectorized :func:`windowed_steering` (no input checks): x_start, x_end (B, 3).

    Returns (coefficients (B, 2, Q), v1 (B,), a (B,), k (B,)); a is NaN where
    the roots are complex (only possible with k_sign given).
    """
    y, target = np.atleast_2d(x_start), np.atleast_2d(x_end)
    c = (target[:, :2] - y[:, :2]) / eps
    D = target[:, 2] - y[:, 2] - eps * (c[:, 0] * y[:, 1] - c[:, 1] * y[:, 0])
    k = np.full(len(y), frequency if k_sign is None else k_sign * frequency)
    basis, M, m = _forms(window, int(k[0]))
    a, sign_alpha_delta = _roots(M, m, c, D, eps, branch)
    if k_sign is None:
        # reversing k reverses alpha and beta: the roots are real where -alpha delta >= 0
        basis_flip, M_flip, _ = _forms(window, -int(k[0]))
        a_flip, _ = _roots(M_flip, m, c, D, eps, branch)
        flip = sign_alpha_delta > 0
        a, k = np.where(flip, a_flip, a), np.where(flip, -k, k)
        bases = np.where(flip[:, None, None, None], basis_flip[None], basis[None])
    else:
        bases = np.broadcast_to(basis, (len(y),) + basis.shape)
    v1 = c[:, 0] - a * m
    q = np.stack([v1, c[:, 1], a], axis=-1)
    return np.einsum("bi,bijq->bjq", q, bases), v1, a, k


def windowed_steering(x_start, x_end, eps: float, *, window: int = 1, frequency: int = 1,
                      k_sign: int | None = None, branch: str = "+") -> IntervalControl:
    """The windowed control that takes the Brockett state x_start to x_end in exactly eps.

    u = W_p [v + a (cos k theta e1 + sin k theta e2)], |k| = ``frequency``.
    The mean of u is c = (x_end - x_start)[:2] / eps = v + a m e1 with
    m = mean(W_p cos k theta) = W_|k| (0 for |k| > p), so v2 = c2 and
    v1 = c1 - a m.  With q = (v1, v2, a) = q0 + a d, q0 = (c1, c2, 0),
    d = (-m, 0, 1) and the area form L(q) = eps^2 q' M q, the x3 row is
    alpha a^2 + beta a + delta = 0 with alpha = eps^2 d'Md,
    beta = 2 eps^2 d'M q0, delta = eps^2 q0'M q0 - D (q0'M q0 = 0: a drift
    sweeps no area), D = x3_end - x3_start - eps (c1 y2 - c2 y1).  Reversing
    the sign of k reverses alpha and beta, so sign k is chosen (default) to
    make -alpha delta >= 0: the roots are then real and of opposite signs;
    ``branch`` picks the larger root ("+", a >= 0), the smaller ("-") or the
    smaller |a| ("min").  window = 0 reproduces
    :func:`mjosc.theory.design.brockett_steering`.
    """
    eps = check_eps(eps)
    check_branch(branch)
    window = check_window(window)
    y = as_state(x_start, 3, name="x_start")
    target = as_state(x_end, 3, name="x_end")
    if isinstance(frequency, bool) or int(frequency) != frequency or frequency < 1:
        raise MjoscError(f"frequency must be a positive integer |k|, got {frequency!r}")
    if k_sign not in (None, 1, -1):
        raise MjoscError(f"k_sign must be None (automatic), 1 or -1, got {k_sign!r}")
    coefficients, v1, a, k = steer_batch(y, target, eps, window=window, frequency=int(frequency), k_sign=k_sign,
                                         branch=branch)
    if not np.isfinite(a[0]):
        raise MjoscError(
            f"k_sign = {k_sign} gives complex amplitudes from {y.tolist()} to {target.tolist()}; "
            "leave k_sign=None to choose the sign of k"
        )
    design = {"v": [float(v1[0]), float((target[1] - y[1]) / eps)], "a": float(a[0]), "k": int(k[0]),
              "window": window, "branch": branch}
    return IntervalControl(coefficients[0], eps, design)
