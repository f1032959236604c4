"""Theory layer: systems, brackets, rank condition, Sigma1 gains, feedback."""

import numpy as np
import pytest

import mjosc
from mjosc.theory import lie, lyapunov, systems
from mjosc.theory.brockett import brockett_gains, brockett_steering
from mjosc.theory.design import sigma1_residual, solve_gains
from mjosc.errors import GainsError, MjoscError, RankConditionError

STATES = [(1.0, 1.0, 1.0), (0.0, 0.0, 1.0), (0.3, -0.7, -2.0), (-1.2, 0.4, 0.05)]


def test_brockett_bracket_matches_paper():
    b = systems.brockett()
    x = np.array([0.3, -1.1, 2.0])
    np.testing.assert_allclose(lie.lie_bracket(b, 0, 1, x), [0.0, 0.0, -2.0], atol=0)


def test_unicycle_bracket_and_rank_everywhere():
    u = systems.unicycle()
    x = np.array([0.2, -0.5, 0.7])
    np.testing.assert_allclose(lie.lie_bracket(u, 0, 1, x), [np.sin(0.7), -np.cos(0.7), 0.0], atol=1e-15)
    report = lie.check_rank_ball(u, 5.0)
    assert report.satisfied
    # A(x) = [f1 f2 [f1,f2]] is orthogonal for the unicycle: all singular values are 1.
    assert report.smallest_singular_value == pytest.approx(1.0, abs=1e-12)


def test_numerical_jacobian_accuracy():
    u = systems.unicycle()
    numeric = mjosc.DriftlessSystem(u.fields, n=3)
    for x in ([0.1, 0.2, 0.3], [3.0, -2.0, 1.4]):
        exact = u.jacobian(0, x)
        approx = numeric.jacobian(0, x)
        assert np.abs(approx - exact).max() <= 1e-8 * max(1.0, np.abs(exact).max())


def test_integrator_structure_and_bracket_choice():
    s = systems.nonholonomic_integrator(3)
    assert (s.n, s.m) == (6, 3)
    assert lie.choose_brackets(s) == [(0, 1), (0, 2), (1, 2)]
    for p, (i, j) in enumerate(lie.all_pairs(3)):
        expected = np.zeros(6)
        expected[3 + p] = -2.0
        np.testing.assert_allclose(lie.lie_bracket(s, i, j, np.ones(6)), expected, atol=0)


def test_rank_condition_failure_names_rank():
    # x' = u1 e1 + u2 e2 in R^3: brackets vanish, rank 2 < 3.
    flat = mjosc.DriftlessSystem([lambda x: np.array([1.0, 0, 0]), lambda x: np.array([0, 1.0, 0])], n=3)
    with pytest.raises(RankConditionError, match="rank 2 < n = 3") as info:
        lie.choose_brackets(flat)
    assert info.value.rank == 2


def test_user_given_pairs_validated():
    s = systems.nonholonomic_integrator(3)
    with pytest.raises(MjoscError, match="pairs"):
        mjosc.OscillatingFeedback(s, 0.5, S=[(0, 1)])
    with pytest.raises(MjoscError, match="j < l"):
        mjosc.OscillatingFeedback(s, 0.5, S=[(1, 0), (0, 2), (1, 2)])


@pytest.mark.parametrize("branch", ["+", "-", "min"])
@pytest.mark.parametrize("eps", [0.25, 1.0, 1.7])
def test_brockett_closed_form_agrees_with_general_solver(branch, eps):
    b = systems.brockett()
    for x in STATES:
        closed = brockett_gains(x, eps, branch=branch)
        general = solve_gains(b, x, eps, branch=branch)
        assert closed.residual <= 1e-12
        assert general.residual <= 1e-10
        np.testing.assert_allclose(general.v, closed.v, atol=1e-12)
        np.testing.assert_allclose(general.a, closed.a, atol=1e-9)
        assert general.k.tolist() == closed.k.tolist()


def test_brockett_closed_form_is_the_papers_formula():
    x1, x2, x3 = 0.4, -0.3, -0.8
    eps = 0.5
    g = brockett_gains((x1, x2, x3), eps, branch="+")
    assert g.v.tolist() == [-x1, -x2]
    assert g.k.tolist() == [-1]
    assert g.a[0] == pytest.approx(-x1 + np.sqrt(x1**2 + 2 * np.pi * abs(x3) / eps), rel=1e-15)
    g0 = brockett_gains((x1, x2, 0.0), eps)
    assert g0.a[0] == 0.0


def test_min_branch_smaller_amplitude():
    for x in STATES:
        plus, minus, small = (brockett_gains(x, 1.0, branch=b).a[0] for b in ("+", "-", "min"))
        assert abs(small) == pytest.approx(min(abs(plus), abs(minus)))


@pytest.mark.parametrize("V", [None, np.diag([2.0, 1.0, 0.5, 1.0, 3.0, 1.5]), "user"])
def test_sigma1_residual_integrator3(V):
    s = systems.nonholonomic_integrator(3)
    if isinstance(V, str):
        V = lyapunov.LyapunovFunction(value=lambda x: np.sum(x**4) / 4 + np.sum(x**2) / 2,
                                      gradient=lambda x: x**3 + x)
    rng = np.random.default_rng(1)
    for x in rng.normal(scale=0.8, size=(5, 6)):
        for branch in ("+", "-", "min"):
            g = solve_gains(s, x, 0.5, V, branch=branch)
            assert g.residual <= 1e-10
            assert sigma1_residual(s, x, 0.5, g, V) <= 1e-10
            assert len(set(np.abs(g.k).tolist())) == len(g.k)  # eq. nonres


def test_quadratic_V_checked():
    with pytest.raises(MjoscError, match="positive definite"):
        lyapunov.quadratic(np.diag([1.0, -1.0, 1.0]))
    with pytest.raises(MjoscError, match="symmetric"):
        lyapunov.quadratic([[1.0, 0.5, 0], [0, 1.0, 0], [0, 0, 1.0]])
    with pytest.raises(MjoscError, match="gradient"):
        mjosc.OscillatingFeedback(systems.brockett(), 1.0, V=lambda x: x @ x)


def test_gains_error_carries_state():
    # f1 = e1, f2 = (0, 1, x1^2): [f1, f2] = (0, 0, 2 x1) vanishes at x1 = 0.
    s = mjosc.DriftlessSystem([lambda x: np.array([1.0, 0, 0]), lambda x: np.array([0, 1.0, x[0] ** 2])], n=3)
    with pytest.raises(GainsError) as info:
        solve_gains(s, [0.0, 0.1, 0.2], 0.5, S=[(0, 1)])
    assert info.value.eps == 0.5
    assert info.value.x.tolist() == [0.0, 0.1, 0.2]


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_eps(bad):
    with pytest.raises(MjoscError, match="eps"):
        mjosc.OscillatingFeedback(systems.brockett(), bad)


def test_bad_inputs():
    b = systems.brockett()
    fb = mjosc.OscillatingFeedback(b, 1.0)
    with pytest.raises(MjoscError, match="shape"):
        fb.gains([1.0, 2.0])
    with pytest.raises(MjoscError, match="finite"):
        fb.gains([1.0, np.nan, 0.0])
    with pytest.raises(MjoscError, match="mode"):
        mjosc.OscillatingFeedback(b, 1.0, mode="continuous")
    with pytest.raises(MjoscError, match="branch"):
        mjosc.OscillatingFeedback(b, 1.0, branch="max")


def test_default_branch_per_mode():
    b = systems.brockett()
    assert mjosc.OscillatingFeedback(b, 1.0).branch == "min"
    assert mjosc.OscillatingFeedback(b, 1.0, mode="classical").branch == "+"


def test_sampled_control_freezes_gains():
    b = systems.brockett()
    fb = mjosc.OscillatingFeedback(b, 0.5)
    x0 = np.array([1.0, 0.5, -0.2])
    u0 = fb.control(0.0, x0)
    # later in the same interval: a different x is ignored, the gains are x0's
    u_mid = fb.control(0.3, np.zeros(3))
    expected = mjosc.control_from_gains(0.3, fb.gains(x0), 0.5, 2)
    np.testing.assert_allclose(u_mid, expected, atol=0)
    np.testing.assert_allclose(u0, mjosc.control_from_gains(0.0, fb.gains(x0), 0.5, 2), atol=0)
    # next interval: recomputed from the state passed then
    np.testing.assert_allclose(fb.control(0.5, np.zeros(3)), [0.0, 0.0], atol=0)


def test_steering_lemma_hits_target():
    rng = np.random.default_rng(7)
    for _ in range(10):
        x_start, x_end = rng.normal(size=3), rng.normal(size=3)
        eps = float(rng.uniform(0.2, 2.0))
        for branch in ("+", "-"):
            g = brockett_steering(x_start, x_end, eps, branch=branch)
            end = mjosc.brockett_propagate(x_start, g, eps, eps)
            np.testing.assert_allclose(end, x_end, atol=1e-12)
    with pytest.raises(MjoscError, match="sign of D"):
        brockett_steering([0, 0, 0], [0, 0, 1], 1.0, k=1)


def test_sigma1_jacobian_matches_finite_differences():
    from mjosc.theory.design import _Geometry, sigma1_jacobian, sigma1_lhs

    s = systems.nonholonomic_integrator(3)
    rng = np.random.default_rng(3)
    x = rng.normal(size=6)
    geometry = _Geometry(s, x, lie.choose_brackets(s))
    v, a, k = rng.normal(size=3), rng.normal(size=3), np.array([1, -2, 3])
    z = np.concatenate([v, a])
    h = 1e-6
    numeric = np.column_stack([
        (sigma1_lhs(geometry, 0.7, *np.split(z + h * e, [3]), k) - sigma1_lhs(geometry, 0.7, *np.split(z - h * e, [3]), k))
        / (2 * h)
        for e in np.eye(6)
    ])
    np.testing.assert_allclose(sigma1_jacobian(geometry, 0.7, v, a, k), numeric, atol=1e-8)


def test_classical_gains_follow_one_root_and_solve_sigma1():
    s = systems.nonholonomic_integrator(3)
    fb = mjosc.OscillatingFeedback(s, 0.5, mode="classical")
    x = np.array([0.5, -0.3, 0.8, 1.0, -0.6, 0.4])
    previous = None
    for _ in range(20):
        fb.control(0.0, x)
        g = fb._previous
        assert g.residual <= 1e-10 and np.all(g.a >= -1e-12)  # branch "+"
        if previous is not None:
            assert g.k.tolist() == previous.k.tolist()  # a small step keeps the root
            assert np.abs(g.a - previous.a).max() < 0.05
        previous = g
        x = x * 0.99


def test_one_state_gains_on_floats_are_bitwise_the_array_form():
    # brockett_gains of one state runs the closed form on Python floats (a sampled loop's per-interval cost);
    # it must give the array form's numbers bit for bit, near c = 0, v1 = 0 and up to |x| ~ 1e150
    from mjosc.theory.brockett import _closed_form_gains

    rng = np.random.default_rng(7)
    special = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 2.0, 0.0], [0.0, -3.0, 0.0]]
    states = np.concatenate([rng.normal(size=(400, 3)) * 10.0 ** rng.uniform(-8, 8, (400, 1)),
                             rng.normal(size=(40, 3)) * 10.0 ** rng.uniform(140, 152, (40, 1)), special])
    for V in (None, lyapunov.scaled(1.7)):
        for branch in ("+", "-", "min"):
            for x in states:
                one = brockett_gains(x, 0.5, branch=branch, V=V)
                grad = x if V is None else np.asarray(V.gradient(x), float)
                ref = _closed_form_gains(x, grad, 0.5, branch)
                for field in ("v", "a", "k"):
                    got, want = getattr(one, field), getattr(ref, field)
                    assert got.shape == want.shape and got.dtype == want.dtype and np.array_equal(got, want)
                assert one.residual == ref.residual and isinstance(one.residual, float)
    with pytest.raises(GainsError):
        brockett_gains((1e200, 1e200, 1e200), 0.5)  # the array form's error, from a state too large for floats
