"""Time scaling under limits, the windowed (continuous) basis and the differential-drive bounds."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mjosc
from mjosc.theory import systems
from mjosc.unicycle import coords
from mjosc.theory.brockett import brockett_gains, brockett_steering
from mjosc.errors import MjoscError
from mjosc.theory.limits import Bound, required_stretch, stretched_gains
from mjosc.theory.lyapunov import scaled
from mjosc.theory.brockett import brockett_propagate
from mjosc.theory.smooth_controls import IntervalControl, steer_batch, windowed_steering
from mjosc.unicycle.limits import TURTLEBOT3_BURGER, DiffDriveLimits, interval_peaks, unicycle_accelerations, \
    unicycle_velocities

STATES = np.array([[1.0, 1.0, 1.0], [0.5, 1.357, -1.475], [-0.3, 0.7, 2.0], [0.0, 0.0, 1.0]])
SPEED = Bound("|u|", lambda x, u: np.linalg.norm(u, axis=1), 0.5)
RATE = Bound("|du|", lambda x, u, du: np.linalg.norm(du, axis=1), 0.3, order=2)


def brockett_ode(control, y, t_end, t_eval=None):
    def rhs(t, x):
        u = control(t)
        return [u[0], u[1], u[0] * x[1] - u[1] * x[0]]

    sol = solve_ivp(rhs, (0.0, t_end), y, method="DOP853", rtol=1e-12, atol=1e-14, t_eval=t_eval)
    return sol.y.T


# -- time scaling ---------------------------------------------------------

@pytest.mark.parametrize("branch", ["+", "-", "min"])
@pytest.mark.parametrize("stretch", [1.0, 2.5, 37.0])
def test_stretched_interval_ends_where_the_unstretched_one_does(branch, stretch):
    eps, gamma = 0.8, 1.1
    gains = brockett_gains(STATES, eps, gamma=gamma, branch=branch)
    plain = brockett_propagate(STATES, gains, eps, eps)
    slow = brockett_propagate(STATES, stretched_gains(gains, stretch), stretch * eps, stretch * eps)
    scale = np.linalg.norm(STATES, axis=1, keepdims=True)
    assert np.all(np.abs(slow - plain) <= 1e-12 * scale)
    assert np.all(np.abs(slow - (1 - gamma * eps) * STATES) <= 1e-12 * scale)


def test_bounded_brockett_run_contracts_exactly_and_respects_the_bounds():
    b = systems.brockett()
    fb = mjosc.OscillatingFeedback(b, 0.5, V=scaled(0.8), bounds=[SPEED, RATE], margin=0.9)
    x0 = STATES[0]
    tr = mjosc.simulate(b, fb, x0, 60.0, points_per_interval=200)
    full = tr.sample_x[:-1][: len(tr.stretch) - 1]
    after = tr.sample_x[1:len(tr.stretch)]
    err = np.linalg.norm(after - 0.6 * full, axis=1) / np.linalg.norm(full, axis=1)
    # exact while stretched; later |a| ~ sqrt|x3| >> |x| and sin(2 pi) = -2.4e-16 sets a floor
    stretched = tr.stretch[: len(err)] > 1
    assert stretched.sum() > 15 and err[stretched].max() < 1e-12 and err.max() < 1e-10
    assert tr.stretch[0] > 5 and tr.stretch[-1] == 1.0 and np.all(np.diff(tr.stretch) <= 1e-12)
    np.testing.assert_allclose(np.diff(tr.sample_t)[:-1], tr.stretch[:-1] * 0.5, rtol=1e-14)
    assert np.linalg.norm(tr.u, axis=1).max() <= 0.9 * 0.5 * (1 + 1e-9)
    # the rate of the stretched control, differenced on the dense output inside the intervals
    peaks = [p.peaks for p in tr.schedule.predictions]
    assert max(p["|du|"] for p in peaks) <= 0.9 * 0.3 * (1 + 1e-12)
    # the ODE of the stretched controls lands on the same states
    ode = mjosc.simulate(b, fb, x0, 12.0, method="DOP853", rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(ode.sample_x[1:3], tr.sample_x[1:3], atol=1e-10)


def test_time_scaling_on_a_non_nilpotent_system_keeps_the_endpoint():
    uni = systems.unicycle()
    fb = mjosc.OscillatingFeedback(uni, 1.0, V=scaled(0.5), bounds=[SPEED], margin=1.0)
    x0 = np.array([0.4, -0.3, 0.6])
    gains = fb.gains(x0)
    plain = solve_ivp(lambda t, y: uni.rhs(y, mjosc.control_from_gains(t, gains, 1.0, 2)), (0, 1.0), x0,
                      method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]
    tr = mjosc.simulate(uni, fb, x0, 8.0, rtol=1e-13, atol=1e-15)
    s = tr.stretch[0]
    assert s > 1.5
    end = tr.at([s])[0]
    assert np.linalg.norm(end - plain) <= 1e-10 * np.linalg.norm(x0)
    assert np.linalg.norm(tr.u, axis=1).max() <= 0.5 * (1 + 1e-6)


def test_bounded_feedback_as_a_stepper_follows_the_schedule():
    b = systems.brockett()
    fb = mjosc.OscillatingFeedback(b, 0.5, V=scaled(1.0), bounds=[SPEED])
    x0 = STATES[1]
    tr = mjosc.simulate(b, fb, x0, 8.0, points_per_interval=50)
    fb.reset()
    times = np.union1d(np.linspace(0, 7.9, 300), tr.sample_t[:-1])  # calls at every t_j, as a loop makes them
    states = tr.at(times)
    u = np.array([fb.control(t, x) for t, x in zip(times, states)])
    # at the interval starts the stepper sees exactly x(t_j); inside, the same stretched eq. S1
    expect = np.array([_stretched_u(tr, t) for t in times])
    np.testing.assert_allclose(u, expect, atol=1e-12)


def _stretched_u(tr, t):
    j = int(np.searchsorted(tr.sample_t, t, side="right") - 1)
    s = tr.stretch[j]
    return mjosc.control_from_gains((t - tr.sample_t[j]) / s, tr.gains[j], tr.eps, 2) / s


def test_non_homogeneous_bound_by_bisection():
    x = np.zeros((5, 3))
    u = np.column_stack([np.linspace(0, 2, 5), np.zeros(5)])
    offset = Bound("u1^2 + 0.1", lambda x, u: u[:, 0] ** 2 + 0.1, 0.5, homogeneous=False)
    s = required_stretch([offset], x, u, margin=1.0)
    assert abs((2.0 / s) ** 2 + 0.1 - 0.5) < 1e-9
    unreachable = Bound("u1 + 1", lambda x, u: u[:, 0] + 1.0, 0.5, homogeneous=False)
    with pytest.raises(MjoscError, match="not met"):
        required_stretch([unreachable], x, u)


@pytest.mark.parametrize("bad", [
    dict(name="", function=abs, limit=1.0), dict(name="a", function=3, limit=1.0),
    dict(name="a", function=abs, limit=-1.0), dict(name="a", function=abs, limit=1.0, order=3),
])
def test_bad_bounds(bad):
    with pytest.raises(MjoscError):
        Bound(**bad)


def test_bad_bound_options():
    b = systems.brockett()
    with pytest.raises(MjoscError, match="margin"):
        mjosc.OscillatingFeedback(b, 0.5, bounds=[SPEED], margin=1.5)
    with pytest.raises(MjoscError, match="sampled"):
        mjosc.OscillatingFeedback(b, 0.5, mode="classical", bounds=[SPEED])
    with pytest.raises(MjoscError, match="Bound"):
        mjosc.OscillatingFeedback(b, 0.5, bounds=["speed"])
    fb = mjosc.OscillatingFeedback(b, 0.5, bounds=[SPEED])
    with pytest.raises(MjoscError, match="one x0"):
        mjosc.simulate(b, fb, STATES, 1.0)


# -- the windowed basis ---------------------------------------------------

@pytest.mark.parametrize("branch", ["+", "-", "min"])
def test_window_zero_is_the_steering_lemma(branch):
    for y in STATES:
        target = np.array([0.2, -0.1, 0.3])
        control = windowed_steering(y, target, 1.3, window=0, branch=branch)
        lemma = brockett_steering(y, target, 1.3, branch=branch)
        assert control.design["k"] == lemma.k[0]
        np.testing.assert_allclose(control.design["a"], lemma.a[0], rtol=1e-12)
        tau = np.linspace(0, 1.3, 11)
        np.testing.assert_allclose(control.path(y, tau), brockett_propagate(y, lemma, 1.3, tau), atol=1e-12)


@pytest.mark.parametrize("window,frequency", [(1, 1), (1, 2), (2, 1), (3, 2), (4, 3), (8, 1)])
def test_windowed_interval_is_exact_against_the_ode(window, frequency):
    eps = 1.7
    for y, target in [(STATES[0], 0.4 * STATES[0]), (STATES[1], 0 * STATES[1]), (STATES[2], STATES[3])]:
        for branch in ("+", "-"):
            control = windowed_steering(y, target, eps, window=window, frequency=frequency, branch=branch)
            assert np.abs(control.endpoint(y) - target).max() < 1e-12
            tau = np.linspace(0, eps, 9)
            ode = brockett_ode(control, y, eps, t_eval=tau)
            assert np.abs(ode - control.path(y, tau)).max() < 1e-9
            assert np.abs(ode[-1] - target).max() < 1e-9
            # continuous at the sampling instants: u = 0 at both ends
            assert np.abs(control(np.array([0.0, eps]))).max() < 1e-12


def test_windowed_time_scaling_identity_and_batch():
    y = STATES[1]
    control = windowed_steering(y, 0 * y, 1.0, window=3, frequency=2)
    slow = control.stretched(12.5)
    assert slow.eps == 12.5
    np.testing.assert_allclose(slow.endpoint(y), control.endpoint(y), atol=1e-12 * np.linalg.norm(y))
    np.testing.assert_allclose(slow.path(y, 12.5 * np.linspace(0, 1, 7)), control.path(y, np.linspace(0, 1, 7)),
                               atol=1e-12)
    np.testing.assert_allclose(slow(2.5), control(0.2) / 12.5, atol=1e-15)
    np.testing.assert_allclose(slow.rate(2.5), control.rate(0.2) / 12.5**2, atol=1e-15)
    coefficients, _, a, _ = steer_batch(STATES, 0.5 * STATES, 1.0, window=3, frequency=2)
    ends = IntervalControl(coefficients, 1.0).endpoint(STATES)
    np.testing.assert_allclose(ends, 0.5 * STATES, atol=1e-12)


def test_windowed_steering_errors():
    with pytest.raises(MjoscError, match="window"):
        windowed_steering(STATES[0], STATES[1], 1.0, window=-1)
    with pytest.raises(MjoscError, match="frequency"):
        windowed_steering(STATES[0], STATES[1], 1.0, frequency=0)
    with pytest.raises(MjoscError, match="eps"):
        windowed_steering(STATES[0], STATES[1], 0.0)
    y = np.array([1.0, 0.0, 0.0])
    control = windowed_steering(y, 0 * y, 1.0)
    with pytest.raises(MjoscError, match="complex"):
        windowed_steering(y, [0, 0, -5.0], 1.0, k_sign=-control.design["k"] if control.design["k"] else 1)


@pytest.mark.parametrize("x3", [5e-324, -5e-324, -1e-320])
@pytest.mark.parametrize("window", [0, 1, 4])
@pytest.mark.parametrize("branch", ["+", "-", "min"])
def test_windowed_steering_of_a_subnormal_displacement_has_real_amplitudes(x3, window, branch):
    # alpha * delta underflowed to 0 for a subnormal D, so sign k was not flipped and the roots were complex
    control = windowed_steering([0.0, 0.0, x3], np.zeros(3), 1.0, window=window, branch=branch)
    assert np.isfinite(control.design["a"]) and abs(control.design["a"]) < 1e-150
    assert np.all(np.isfinite(control.coefficients)) and np.max(np.abs(control.coefficients)) < 1e-150


# -- differential drive ---------------------------------------------------

def test_unicycle_velocities_match_the_coordinate_map():
    rng = np.random.default_rng(1)
    poses = rng.uniform(-1, 1, (20, 3))
    x = coords.pose_to_brockett(poses)
    u = rng.normal(size=(20, 2))
    v, w = unicycle_velocities(x, u)
    v_ref, w_ref = coords.brockett_to_unicycle_input(poses, u[:, 0], u[:, 1])
    np.testing.assert_allclose(v, v_ref, atol=1e-14)
    np.testing.assert_allclose(w, w_ref, atol=1e-14)


def test_unicycle_accelerations_are_the_rates_of_v_and_w():
    y = coords.pose_to_brockett([1.0, 1.0, 0.5])
    control = windowed_steering(y, 0.3 * y, 5.0, window=2)
    tau = np.linspace(0.5, 4.5, 41)
    h = 1e-5
    def vw(t):
        return np.array(unicycle_velocities(control.path(y, t), control(t)))
    numeric = (vw(tau + h) - vw(tau - h)) / (2 * h)
    dv, dw = unicycle_accelerations(control.path(y, tau), control(tau), control.rate(tau))
    np.testing.assert_allclose(np.array([dv, dw]), numeric, atol=1e-7)


def test_interval_peaks_and_rim_bound():
    y = coords.pose_to_brockett([1.0, 1.0, 0.5])
    gains = brockett_gains(y, 10.0, gamma=0.1, branch="min")
    peaks = interval_peaks(y, gains, 10.0)
    assert peaks["wheel"] <= peaks["v"] + 0.08 * peaks["w"] + 1e-15
    rim = TURTLEBOT3_BURGER.bounds()[0]
    s = required_stretch([rim], brockett_propagate(y, gains, 10.0, np.linspace(0, 10, 513)),
                         mjosc.control_from_gains(np.linspace(0, 10, 513), gains, 10.0, 2), margin=1.0)
    np.testing.assert_allclose(s, peaks["wheel"] / 0.22, rtol=1e-12)
    assert TURTLEBOT3_BURGER.turn_rate_max == pytest.approx(2.75)
    assert [b.name for b in TURTLEBOT3_BURGER.bounds()] == ["wheel rim speed", "linear acceleration",
                                                            "angular acceleration"]
    with pytest.raises(MjoscError, match="track"):
        DiffDriveLimits(0.22, 0.0)
