"""The degree-2 oscillating feedback, sampled mode (docs/second_order.md).

:class:`SecondOrderFeedback` has the interface of
:class:`mjosc.OscillatingFeedback` (``gains(x)``, ``control(t, x)``,
``reset()``) and is what ``OscillatingFeedback(system, eps)`` returns when the
fields and first-order brackets do not span R^n.  Gains are solved from eq.
Sigma2 at each sampling instant and held over the interval.

Systems with a chained-form chart (the kinematic car, :func:`car_chart`) are
stabilized in chained coordinates z = Phi(x): the gains solve eq. Sigma2 for
``chained(4)`` at z(t_j) (where the expansion is exact), the chained path over
the interval is known in closed form, and the car inputs are the chained
inputs mapped along that path, so the car follows z(t) = Phi(x(t)) exactly and
z(t_j + eps) = z(t_j) - eps grad V(z(t_j)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from mjosc.checks import choice
from mjosc.errors import MjoscError
from mjosc.theory.design import check_eps
from mjosc.theory.feedback import OscillatingFeedback, check_mode
from mjosc.theory.iterated import TrigPolyStack
from mjosc.theory.lie import choose_brackets2, validate_choice
from mjosc.theory.lyapunov import LyapunovFunction, as_lyapunov
from mjosc.theory.second_order import (
    SECOND_ORDER_BRANCHES, SecondOrderGains, chained_path, solve_second_order_gains,
)
from mjosc.theory.systems import (
    DriftlessSystem, as_state, car_inputs_from_chained, car_to_chained, chained, chained_to_car,
)


@dataclass(frozen=True)
class ChainedChart:
    """A map of a system onto a chained form: z = to_chained(x), x = from_chained(z),
    system inputs = inputs_from_chained(x, u_chained)."""

    chained_system: DriftlessSystem
    to_chained: Callable[[np.ndarray], np.ndarray]
    from_chained: Callable[[np.ndarray], np.ndarray]
    inputs_from_chained: Callable[[np.ndarray, np.ndarray], np.ndarray]
    name: str = "chart"


def car_chart(wheelbase: float = 1.0) -> ChainedChart:
    """The kinematic car onto ``chained(4)`` (:func:`mjosc.systems.car_to_chained` and its inverse)."""
    return ChainedChart(
        chained_system=chained(4),
        to_chained=lambda x: car_to_chained(x, wheelbase),
        from_chained=lambda z: chained_to_car(z, wheelbase),
        inputs_from_chained=lambda x, u: car_inputs_from_chained(x, u, wheelbase),
        name=f"car(L={wheelbase:g}) -> chained4",
    )


def chart_for(system: DriftlessSystem) -> ChainedChart | None:
    """The built-in chart of a system (the kinematic car's), else None."""
    if system.name == "kinematic_car" and system.n == 4 and system.m == 2 and "wheelbase" in system.params:
        return car_chart(system.params["wheelbase"])
    return None


@dataclass
class ChartGains:
    """Gains of a system with a chart: the chained gains at z0 = to_chained(x) and the map back."""

    chained: SecondOrderGains
    z0: np.ndarray
    chart: ChainedChart

    @property
    def residual(self) -> float:
        return self.chained.residual

    @property
    def eps(self) -> float:
        return self.chained.eps

    def __post_init__(self):
        self._path = TrigPolyStack(chained_path(self.z0, self.chained))

    def chained_state(self, s) -> np.ndarray:
        """The exact chained state z at offsets s in [0, eps]: s.shape + (n,)."""
        return self._path(np.asarray(s, dtype=float) / self.chained.eps)

    def path(self, s) -> np.ndarray:
        """System states at offsets s, from the exact chained path."""
        return self.chart.from_chained(self.chained_state(s))

    def control(self, s) -> np.ndarray:
        """System inputs at offsets s in [0, eps] from the interval start (not periodic in s)."""
        return self.chart.inputs_from_chained(self.path(s), self.chained.control(s))

    def as_dict(self) -> dict:
        return {"chart": self.chart.name, "z0": self.z0.tolist(), **self.chained.as_dict()}


def _pulled_back(V: LyapunovFunction, chart: ChainedChart) -> LyapunovFunction:
    """V(to_chained(x)) on the system's states (its gradient by central differences)."""

    def value(x):
        return V.value(chart.to_chained(np.asarray(x, float)))

    def gradient(x):
        x = np.asarray(x, float)
        steps = 6e-6 * np.maximum(1.0, np.abs(x))
        return np.array([(value(x + h * e) - value(x - h * e)) / (2 * h) for h, e in zip(steps, np.eye(len(x)))])

    return LyapunovFunction(value=value, gradient=gradient, name=f"{V.name} in chained coordinates")


class SecondOrderFeedback(OscillatingFeedback):
    """Sampled oscillating feedback generating first- and second-order Lie brackets.

    Parameters
    ----------
    system:
        A :class:`mjosc.DriftlessSystem` whose fields with brackets of degree
        <= 2 span R^n at the origin (RankConditionError otherwise).
    eps:
        Sampling interval (> 0).
    V:
        Lyapunov function (default |x|^2/2); with a chart it is a function of the chained state z.
    mode:
        Only ``"sampled"``.
    branch:
        Signs of the pair amplitudes: ``"min"`` (default), ``"+"`` or ``"-"``.
    brackets, frequencies:
        A :class:`mjosc.theory.lie.BracketChoice` and ((k...), (p...)); defaults chosen automatically.
    chart:
        A :class:`ChainedChart`; default :func:`chart_for` (the car's); ``False`` designs in the
        system's own coordinates (then the expansion is exact only for nilpotent systems).
    S, closed_form:
        Accepted for :class:`OscillatingFeedback` compatibility; must be None / False.
    """

    #: time scaling under limits (mjosc.theory.limits) is built for the first-order design only
    bounds: tuple = ()

    def __init__(self, system: DriftlessSystem, eps: float, V=None, mode: str = "sampled", *, branch: str | None = None,
                 S=None, frequencies=None, closed_form: bool | None = None, brackets=None, chart=None):
        if not isinstance(system, DriftlessSystem):
            raise MjoscError(f"system must be a mjosc.DriftlessSystem, got {type(system).__name__}")
        if check_mode(mode) != "sampled":
            raise MjoscError(
                f"{system.name} needs degree-2 brackets; the degree-2 design runs in sampled mode only, "
                "use mode='sampled'"
            )
        if S is not None or closed_form:
            raise MjoscError("S and closed_form belong to the first-order design; pass brackets=BracketChoice(...)")
        self.system = system
        self.eps = check_eps(eps)
        self.mode = "sampled"
        self.branch = choice(branch if branch is not None else "min", SECOND_ORDER_BRANCHES, "branch")
        self.chart = chart_for(system) if chart is None else (chart or None)
        self.design_system = self.chart.chained_system if self.chart else system
        if self.design_system.n != system.n:
            raise MjoscError(f"the chart maps to n = {self.design_system.n} states, the system has n = {system.n}")
        self.design_V = as_lyapunov(V, system.n)
        self.V = _pulled_back(self.design_V, self.chart) if self.chart else self.design_V
        self.brackets = (validate_choice(self.design_system, brackets) if brackets is not None
                         else choose_brackets2(self.design_system))
        self.frequencies = frequencies
        self.S = None
        self.closed_form = False
        self._frozen = None
        # solve once at the origin: bad frequencies fail here, not mid-run
        self._solve(np.zeros(system.n))

    def _solve(self, z) -> SecondOrderGains:
        return solve_second_order_gains(
            self.design_system, z, self.eps, self.design_V, brackets=self.brackets,
            frequencies=self.frequencies, branch=self.branch,
        )

    def gains(self, x):
        """Gains of eq. Sigma2 at x (in chained coordinates when the system has a chart)."""
        x = as_state(x, self.system.n)
        if self.chart is None:
            return self._solve(x)
        z = self.chart.to_chained(x)
        return ChartGains(chained=self._solve(z), z0=z, chart=self.chart)

    def reset(self) -> None:
        self._frozen = None

    def control(self, t: float, x) -> np.ndarray:
        """u(t, x): gains from the x passed at the first call in each interval, held over it."""
        t = float(t)
        if not math.isfinite(t):
            raise MjoscError(f"t must be finite, got {t!r}")
        j = self.interval_index(t)
        if self._frozen is None or self._frozen[0] != j:
            self._frozen = (j, self.gains(x))
        return self._frozen[1].control(t - j * self.eps)

    def __repr__(self) -> str:
        chart = f", chart={self.chart.name!r}" if self.chart else ""
        return f"SecondOrderFeedback({self.system.name}, eps={self.eps:g}, branch={self.branch!r}{chart})"
