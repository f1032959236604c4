"""Simulation: exactness on nilpotent systems, decay, Volterra expansion and its bound."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mjosc
from mjosc.theory import systems, volterra
from mjosc.theory.design import Gains
from mjosc.errors import MjoscError
from mjosc.theory.feedback import control_from_gains

BROCKETT_STATES = np.array([[1.0, 1.0, 1.0], [0.0, 0.0, 1.0], [0.3, -0.7, -2.0], [-1.2, 0.4, 0.05]])


@pytest.mark.parametrize("eps", [0.2, 0.5, 1.0, 1.5])
@pytest.mark.parametrize("branch", ["+", "-", "min"])
def test_brockett_one_interval_is_exactly_1_minus_eps(eps, branch):
    b = systems.brockett()
    fb = mjosc.OscillatingFeedback(b, eps, branch=branch)
    tr = mjosc.simulate(b, fb, BROCKETT_STATES, eps)  # batched, exact closed form
    np.testing.assert_allclose(tr.x[:, -1], (1 - eps) * BROCKETT_STATES, atol=1e-12)
    # the same by an ODE solver, to 1e-9
    ode = mjosc.simulate(b, fb, BROCKETT_STATES[0], eps, method="DOP853", rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(ode.x[-1], (1 - eps) * BROCKETT_STATES[0], atol=1e-9)


def test_closed_form_path_matches_ode_inside_interval():
    b = systems.brockett()
    fb = mjosc.OscillatingFeedback(b, 0.7)
    x0 = BROCKETT_STATES[2]
    exact = mjosc.simulate(b, fb, x0, 2.1)
    ode = mjosc.simulate(b, fb, x0, 2.1, method="DOP853", rtol=1e-12, atol=1e-14)
    times = np.linspace(0, 2.1, 37)
    np.testing.assert_allclose(exact.at(times), ode.at(times), atol=1e-9)


@pytest.mark.parametrize("eps", [0.3, 1.0])
def test_integrator3_exact(eps):
    s = systems.nonholonomic_integrator(3)
    fb = mjosc.OscillatingFeedback(s, eps)
    for x0 in ([0.5, -0.3, 0.8, 1.0, -0.6, 0.4], [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]):
        tr = mjosc.simulate(s, fb, x0, eps, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(tr.x[-1], (1 - eps) * np.array(x0), atol=1e-9)


def test_eps_regimes_on_brockett():
    b = systems.brockett()
    x0 = np.array([1.0, 1.0, 1.0])
    for eps, factor in ((1.5, -0.5), (2.0, -1.0), (2.5, -1.5)):
        tr = mjosc.simulate(b, mjosc.OscillatingFeedback(b, eps), x0, 4 * eps)
        np.testing.assert_allclose(tr.sample_x[-1], factor**4 * x0, rtol=1e-9)


def test_gamma_scales_the_step():
    b = systems.brockett()
    x0 = np.array([0.5, -1.0, 2.0])
    fb = mjosc.OscillatingFeedback(b, 0.5, mjosc.theory.lyapunov.scaled(0.4))
    tr = mjosc.simulate(b, fb, x0, 0.5)
    np.testing.assert_allclose(tr.x[-1], (1 - 0.4 * 0.5) * x0, atol=1e-12)


def test_unicycle_V_decreases_for_small_eps():
    u = systems.unicycle()
    x0 = np.array([0.5, -0.3, 0.4])
    fb = mjosc.OscillatingFeedback(u, 0.5)
    tr = mjosc.simulate(u, fb, x0, 5.0)
    V_samples = np.array([fb.V.value(x) for x in tr.sample_x])
    assert V_samples[0] / V_samples[1] > 2.5  # about 3x in the first interval
    assert np.all(np.diff(V_samples) < 0)
    assert V_samples[-1] < 1e-5 * V_samples[0]


@pytest.mark.parametrize("x0", [(0.0, 0.0, 1.0), (1.0, 1.0, 1.0)])
def test_classical_solutions_decay(x0):
    b = systems.brockett()
    fb = mjosc.OscillatingFeedback(b, 1.0, mode="classical")
    tr = mjosc.simulate(b, fb, x0, 20.0)
    norms = np.linalg.norm(tr.at([5.0, 10.0, 20.0]), axis=1)
    assert np.all(np.diff(norms) < 0)
    rate = np.log(norms[0] / norms[2]) / 15.0
    assert 0.35 < rate < 0.7  # about 0.5 per second
    # insensitive to the solver tolerance with branch "+"
    loose = mjosc.simulate(b, fb, x0, 20.0, rtol=1e-7, atol=1e-9)
    assert np.linalg.norm(loose.at([20.0])[0]) == pytest.approx(norms[2], rel=0.05)


def test_volterra_expansion_order_and_bound():
    """Fixed open-loop controls: halving eps cuts the error about 8x, under the Lemma's bound."""
    u = systems.unicycle()
    x0 = np.array([0.5, -0.3, 0.4])
    g = Gains(v=np.array([-0.4, 0.3]), a=np.array([1.5]), k=np.array([1]), S=[(0, 1)])
    errors = []
    for eps in (0.4, 0.2, 0.1):
        sol = solve_ivp(lambda t, y: u.rhs(y, control_from_gains(t, g, eps, 2)), (0, eps), x0,
                        method="DOP853", rtol=1e-13, atol=1e-15)
        expansion = volterra.oscillating_expansion(u, x0, g, eps)
        generic = volterra.second_order_expansion(u, x0, lambda t: control_from_gains(t, g, eps, 2), eps)
        np.testing.assert_allclose(generic, expansion, atol=1e-10)
        error = np.linalg.norm(sol.y[:, -1] - expansion)
        bound = volterra.lemma_constants(u, x0, g, eps, L=1.0, H=1.0).bound(eps, 3)
        assert error <= bound
        errors.append(error)
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    np.testing.assert_allclose(ratios, 8.0, rtol=0.05)


def test_volterra_closed_loop_order():
    """With the designed gains a ~ sqrt(|x|/eps) (eq. a_v_estimates) the one-interval error is O(eps^1.5)."""
    u = systems.unicycle()
    x0 = np.array([0.5, -0.3, 0.4])
    errors = []
    for eps in (0.2, 0.1, 0.05):
        fb = mjosc.OscillatingFeedback(u, eps, branch="+")
        tr = mjosc.simulate(u, fb, x0, eps, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(volterra.oscillating_expansion(u, x0, fb.gains(x0), eps), (1 - eps) * x0, atol=1e-12)
        errors.append(np.linalg.norm(tr.x[-1] - (1 - eps) * x0))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    np.testing.assert_allclose(ratios, 2**1.5, rtol=0.05)


def test_volterra_exact_on_brockett():
    b = systems.brockett()
    g = mjosc.brockett_gains([0.4, 0.2, -0.9], 0.8, branch="-")
    expansion = volterra.oscillating_expansion(b, [0.4, 0.2, -0.9], g, 0.8)
    exact = mjosc.brockett_propagate([0.4, 0.2, -0.9], g, 0.8, 0.8)
    np.testing.assert_allclose(expansion, exact, atol=1e-14)


def test_remainder_bound_series():
    # the bound's leading term is M (L^2 + H M sqrt(n)) U^3 tau^3 / 6
    L, H, M, U, n = 1.3, 0.7, 2.0, 1.1, 3
    for tau in (1e-2, 1e-3):
        leading = M * (L**2 + H * M * np.sqrt(n)) / 6 * (U * tau) ** 3
        assert volterra.remainder_bound(L, H, M, U, tau, n) == pytest.approx(leading, rel=20 * U * tau)
    with pytest.raises(MjoscError):
        volterra.remainder_bound(-1, H, M, U, 0.1, n)


def test_simulate_bad_inputs():
    b = systems.brockett()
    fb = mjosc.OscillatingFeedback(b, 1.0)
    with pytest.raises(MjoscError, match="x0"):
        mjosc.simulate(b, fb, [1.0, 2.0], 1.0)
    with pytest.raises(MjoscError, match="finite"):
        mjosc.simulate(b, fb, [1.0, np.nan, 2.0], 1.0)
    with pytest.raises(MjoscError, match="t_final"):
        mjosc.simulate(b, fb, [1.0, 1.0, 2.0], -1.0)
    tr = mjosc.simulate(b, fb, [1.0, 1.0, 2.0], 2.0)
    with pytest.raises(MjoscError, match="report times"):
        tr.at([3.0])


def test_a_classical_run_past_its_evaluation_budget_says_where_it_stalled():
    b = mjosc.theory.systems.brockett()
    feedback = mjosc.OscillatingFeedback(b, 0.5, mode="classical")
    with pytest.raises(mjosc.MjoscError, match=r"stalled: 500 evaluations by t = .* at \|x\| = "):
        mjosc.simulate(b, feedback, [0.0, 0.6, -0.4], 5.0, max_evaluations=500)
    with pytest.raises(mjosc.MjoscError, match="max_evaluations"):
        mjosc.simulate(b, feedback, [0.0, 0.6, -0.4], 5.0, max_evaluations=0)
    full = mjosc.simulate(b, feedback, [0.0, 0.6, -0.4], 5.0, max_evaluations=100_000)
    assert np.array_equal(full.x, mjosc.simulate(b, feedback, [0.0, 0.6, -0.4], 5.0).x)
