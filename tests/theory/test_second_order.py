"""Degree-2 design: brackets, rank condition, eq. Sigma2 oracles, chained form and the kinematic car."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mjosc
from mjosc import lie, lyapunov, systems
from mjosc.errors import GainsError, MjoscError, RankConditionError
from mjosc.theory.lie import BracketChoice, choose_brackets2, second_bracket, validate_choice
from mjosc.theory.second_order import (
    Expansion, chained_propagate, check_second_order_frequencies, choose_frequencies, resonances,
    sigma2_residual, solve_second_order_gains, third_order_expansion,
)
from mjosc.theory.second_order_feedback import SecondOrderFeedback, car_chart

WHEELBASE = 0.6


def swapped_chained4() -> mjosc.DriftlessSystem:
    """x1' = u1, x2' = u2, x3' = x1 u2, x4' = x3 u2: needs [f2, [f2, f1]] = (1, 0, 1) triple."""
    return mjosc.DriftlessSystem(
        [lambda x: np.array([1.0, 0, 0, 0]), lambda x: np.array([0, 1.0, x[0], x[2]])], n=4, name="swapped",
    )


def test_second_brackets_match_hand_computation():
    chained = systems.chained(4)
    car = systems.kinematic_car(WHEELBASE)
    rng = np.random.default_rng(0)
    for x in rng.uniform(-0.8, 0.8, size=(5, 4)):
        np.testing.assert_allclose(second_bracket(chained, (0, 0, 1), x), [0, 0, 0, 1.0], atol=1e-9)
        np.testing.assert_allclose(second_bracket(chained, (1, 0, 1), x), np.zeros(4), atol=1e-9)
        # car: [f1, [f1, f2]] = sec^2(phi) / L (-sin theta, cos theta, 0, 0)
        theta, phi = x[2], x[3]
        expected = np.array([-np.sin(theta), np.cos(theta), 0.0, 0.0]) / (WHEELBASE * np.cos(phi) ** 2)
        np.testing.assert_allclose(second_bracket(car, (0, 0, 1), x), expected, atol=1e-8)


def test_bracket_choice_and_rank():
    assert choose_brackets2(systems.chained(4)) == BracketChoice(pairs=[(0, 1)], triples=[(0, 0, 1)])
    assert choose_brackets2(systems.kinematic_car(WHEELBASE)) == BracketChoice(pairs=[(0, 1)], triples=[(0, 0, 1)])
    assert choose_brackets2(swapped_chained4()) == BracketChoice(pairs=[(0, 1)], triples=[(1, 0, 1)])
    assert choose_brackets2(systems.chained(3)).triples == []
    # first-order design refuses these systems today, as before
    with pytest.raises(RankConditionError, match="first-order"):
        lie.choose_brackets(systems.chained(4))


def test_degree_three_systems_get_a_clear_error():
    with pytest.raises(RankConditionError, match="degree 3 or higher") as info:
        choose_brackets2(systems.chained(5))
    assert (info.value.rank, info.value.n) == (4, 5)
    with pytest.raises(RankConditionError, match="degree 3 or higher"):
        mjosc.OscillatingFeedback(systems.chained(5), 0.5)


def test_three_distinct_fields_named():
    # f3 = e3 + x1 x2 e4: only [f1, [f2, f3]] = e4 reaches x4
    s = mjosc.DriftlessSystem(
        [lambda x: np.array([1.0, 0, 0, 0]), lambda x: np.array([0, 1.0, 0, 0]),
         lambda x: np.array([0, 0, 1.0, x[0] * x[1]])], n=4, name="distinct",
    )
    with pytest.raises(RankConditionError, match="three distinct fields"):
        choose_brackets2(s)
    with pytest.raises(MjoscError, match="three distinct"):
        validate_choice(s, BracketChoice(pairs=[], triples=[(0, 1, 2)]))


def test_frequencies_non_resonant():
    assert choose_frequencies(1, 1) == ((3,), (2,))
    for pairs, triples in ((0, 1), (1, 1), (2, 1), (1, 2), (3, 1)):
        k, p = choose_frequencies(pairs, triples)
        assert resonances(k, p) == []
        assert len(k) == pairs and len(p) == triples
    assert resonances((2,), (1,)) != []  # k = 2p couples the pair to the triple
    with pytest.raises(MjoscError, match="resonate"):
        check_second_order_frequencies(((4,), (2,)), 1, 1)


@pytest.mark.parametrize("system", [systems.kinematic_car(WHEELBASE), swapped_chained4()], ids=["car", "swapped"])
def test_leading_columns_are_the_brackets(system):
    # pair: eps^2 a^2 / (4 pi k) [f_j, f_l]; triple (j, j, l): -eps^3 b^3 / (32 pi^2 p^2) [f_j, [f_j, f_l]]
    choice = choose_brackets2(system)
    eps = 0.4
    x = np.array([0.1, -0.2, 0.3, 0.25])
    gains = solve_second_order_gains(system, np.zeros(4), eps, brackets=choice)
    expansion = Expansion(system, x, eps, gains.design)
    L = expansion.leading_matrix()
    (k,), (p,) = choose_frequencies(1, 1)
    np.testing.assert_allclose(L[:, 2], eps**2 / (4 * np.pi * k) * lie.lie_bracket(system, 0, 1, x), atol=1e-12)
    i, j, l = choice.triples[0]
    sign = 1.0 if i == j else -1.0  # [f_l, [f_j, f_l]] = -[f_l, [f_l, f_j]]
    np.testing.assert_allclose(
        L[:, 3], -sign * eps**3 / (32 * np.pi**2 * p**2) * second_bracket(system, (i, j, l), x), atol=1e-11,
    )


def _ode_end(system, x, gains, eps):
    sol = solve_ivp(lambda t, y: system.rhs(y, gains.control(t)), (0.0, eps), x, method="DOP853",
                    rtol=1e-12, atol=1e-14)
    return sol.y[:, -1]


@pytest.mark.parametrize("eps", [0.2, 0.5, 1.0])
@pytest.mark.parametrize("V", [None, np.diag([2.0, 1.0, 0.5, 3.0])], ids=["identity", "P"])
def test_one_interval_oracle_chained4(eps, V):
    s = systems.chained(4)
    Vf = lyapunov.as_lyapunov(V, 4)
    rng = np.random.default_rng(11)
    for x in rng.uniform(-1.0, 1.0, size=(4, 4)):
        gains = solve_second_order_gains(s, x, eps, V, branch="min")
        target = x - eps * Vf.gradient(x)
        assert gains.residual <= 1e-12 * max(1.0, np.linalg.norm(Vf.gradient(x)))
        # exact polynomial propagation (closed form, independent of the Chen-Fliess tensors)
        np.testing.assert_allclose(chained_propagate(x, gains, eps), target, rtol=0, atol=1e-9)
        # a tight ODE solve of the same controls
        np.testing.assert_allclose(_ode_end(s, x, gains, eps), target, rtol=0, atol=1e-9)


def test_residual_checked_independently():
    rng = np.random.default_rng(5)
    eps = 0.5
    for system in (systems.chained(4), systems.kinematic_car(WHEELBASE), swapped_chained4()):
        for x in rng.uniform(-0.5, 0.5, size=(3, 4)):
            gains = solve_second_order_gains(system, x, eps, branch="+")
            assert np.all(gains.a >= 0)
            # the residual recomputed from scratch, and the expansion by quadrature of the signal u(t)
            assert sigma2_residual(system, x, eps, gains) == pytest.approx(gains.residual, abs=1e-12)
            by_quadrature = third_order_expansion(system, x, gains.control, eps)
            np.testing.assert_allclose(by_quadrature, x - eps * x, atol=1e-9)


def test_car_direct_design_truncation_is_small_and_decays():
    # Without the chart the expansion is not exact (the car is not nilpotent).  The remainder is of
    # degree 4 in eps |u| ~ eps b ~ (eps |x|)^(1/3), so it scales as eps^(4/3) at fixed x: halving
    # eps divides it by 2^(4/3) = 2.52, while the step eps |x| only halves.
    car = systems.kinematic_car(WHEELBASE)
    x = np.array([0.2, -0.1, 0.15, 0.1])
    errors = []
    for eps in (0.2, 0.1):
        gains = solve_second_order_gains(car, x, eps)
        errors.append(np.linalg.norm(_ode_end(car, x, gains, eps) - (1 - eps) * x))
    assert 0.3 < errors[1] / errors[0] < 0.45
    assert errors[0] < 0.01 * 0.2 * np.linalg.norm(x)
    fb = SecondOrderFeedback(car, 0.2, chart=False)
    tr = mjosc.simulate(car, fb, x, 2.0, rtol=1e-9, atol=1e-12)
    V = np.array([fb.V.value(p) for p in tr.sample_x])
    assert np.all(np.diff(V) < 0) and V[-1] < 0.05 * V[0]
    # simulate rebuilt an OscillatingFeedback from its fields for another mode (AttributeError 'margin')
    with pytest.raises(MjoscError, match="SecondOrderFeedback runs in sampled mode only"):
        mjosc.simulate(car, fb, x, 1.0, mode="classical")


def test_gains_failures_raise_with_state():
    with pytest.raises(GainsError) as info:
        bad_V = lyapunov.LyapunovFunction(value=lambda x: 0.0, gradient=lambda x: np.full(4, np.nan))
        solve_second_order_gains(systems.chained(4), np.ones(4), 0.5, bad_V)
    assert info.value.eps == 0.5 and info.value.x.tolist() == [1.0] * 4
    # f1's x4-row vanishes at x1 = -1, so [f1, [f1, f2]] does too: A(x) is singular there
    s = mjosc.DriftlessSystem(
        [lambda x: np.array([1.0, 0, x[1], (1 + x[0]) * x[2]]), lambda x: np.array([0, 1.0, 0, 0])], n=4,
    )
    with pytest.raises(GainsError) as info:
        solve_second_order_gains(s, [-1.0, 0.1, 0.1, 0.1], 0.5)
    assert info.value.x.tolist() == [-1.0, 0.1, 0.1, 0.1]
    assert not np.isfinite(info.value.residual) or info.value.residual > 1e-10


def test_bad_inputs():
    s = systems.chained(4)
    for eps in (0.0, -1.0, float("nan")):
        with pytest.raises(MjoscError, match="eps"):
            mjosc.OscillatingFeedback(s, eps)
    with pytest.raises(MjoscError, match="shape"):
        solve_second_order_gains(s, np.zeros(3), 0.5)
    with pytest.raises(MjoscError, match="finite"):
        solve_second_order_gains(s, [0, np.nan, 0, 0], 0.5)
    with pytest.raises(MjoscError, match="sampled mode only"):
        mjosc.OscillatingFeedback(s, 0.5, mode="classical")
    with pytest.raises(MjoscError, match="branch"):
        mjosc.OscillatingFeedback(s, 0.5, branch="max")
    with pytest.raises(MjoscError, match="wheelbase"):
        systems.kinematic_car(-1.0)
    with pytest.raises(MjoscError, match=">= 3"):
        systems.chained(2)
    with pytest.raises(MjoscError, match="pi/2"):
        systems.car_to_chained([0, 0, 2.0, 0])


def test_dispatch_and_sampled_control():
    assert isinstance(mjosc.OscillatingFeedback(systems.chained(4), 0.5), SecondOrderFeedback)
    assert isinstance(mjosc.OscillatingFeedback(systems.kinematic_car(WHEELBASE), 0.5), SecondOrderFeedback)
    three = mjosc.OscillatingFeedback(systems.chained(3), 0.5)
    assert not isinstance(three, SecondOrderFeedback) and three.S == [(0, 1)]
    fb = mjosc.OscillatingFeedback(systems.chained(4), 0.5)
    x0 = np.array([0.3, -0.2, 0.1, 0.4])
    fb.control(0.0, x0)
    # held over the interval: the x passed later is ignored
    np.testing.assert_allclose(fb.control(0.3, np.zeros(4)), fb.gains(x0).control(0.3), atol=0)
    np.testing.assert_allclose(fb.control(0.5, np.zeros(4)), [0.0, 0.0], atol=1e-15)


def test_chained4_decays_exponentially_from_20_starts():
    s = systems.chained(4)
    eps, intervals = 0.5, 5
    fb = mjosc.OscillatingFeedback(s, eps)
    starts = np.random.default_rng(2026).uniform(-1.0, 1.0, size=(20, 4))
    tr = mjosc.simulate(s, fb, starts, intervals * eps, rtol=1e-9, atol=1e-11)
    factors = (1 - eps) ** np.arange(intervals + 1)
    np.testing.assert_allclose(tr.sample_x, factors[None, :, None] * starts[:, None, :], rtol=0, atol=1e-8)


def test_car_chart_maps():
    rng = np.random.default_rng(3)
    states = np.column_stack([rng.uniform(-1, 1, (10, 2)), rng.uniform(-0.9, 0.9, (10, 2))])
    z = systems.car_to_chained(states, WHEELBASE)
    np.testing.assert_allclose(systems.chained_to_car(z, WHEELBASE), states, atol=1e-13)
    car, chained = systems.kinematic_car(WHEELBASE), systems.chained(4)
    for x, u in zip(states, rng.normal(size=(10, 2))):
        u_car = systems.car_inputs_from_chained(x, u, WHEELBASE)
        np.testing.assert_allclose(systems.chained_inputs_from_car(x, u_car, WHEELBASE), u, atol=1e-12)
        # d/dt Phi(x) along the car with u_car equals the chained velocity with u (4-point differences)
        velocity = car.rhs(x, u_car)
        h = 1e-4 / np.linalg.norm(velocity)
        phi = [systems.car_to_chained(x + q * h * velocity, WHEELBASE) for q in (-2, -1, 1, 2)]
        dz = (phi[0] - 8 * phi[1] + 8 * phi[2] - phi[3]) / (12 * h)
        np.testing.assert_allclose(dz, chained.rhs(systems.car_to_chained(x, WHEELBASE), u), rtol=1e-8, atol=1e-9)


def test_car_decays_exponentially_from_20_starts():
    car = systems.kinematic_car(WHEELBASE)
    eps, intervals = 0.5, 4
    fb = mjosc.OscillatingFeedback(car, eps)
    rng = np.random.default_rng(7)
    starts = np.column_stack([rng.uniform(-0.5, 0.5, (20, 2)), rng.uniform(-0.6, 0.6, (20, 2))])
    tr = mjosc.simulate(car, fb, starts, intervals * eps, rtol=1e-9, atol=1e-11)
    z = systems.car_to_chained(tr.sample_x, WHEELBASE)
    factors = (1 - eps) ** np.arange(intervals + 1)
    np.testing.assert_allclose(z, factors[None, :, None] * z[:, :1, :], rtol=0, atol=1e-7)
    norms = np.linalg.norm(tr.sample_x, axis=-1)
    assert np.all(np.diff(np.log(norms[:, 1:]), axis=1) < np.log(0.8))  # each interval shrinks |x|
    # inside an interval the car follows the chained path mapped back
    gains = fb.gains(starts[0])
    offsets = np.linspace(0, eps, 9)
    np.testing.assert_allclose(tr.at(offsets)[0], car_chart(WHEELBASE).from_chained(
        chained_propagate(gains.z0, gains.chained, offsets)), atol=1e-8)
