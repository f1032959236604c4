"""Fast parking under TurtleBot3 Burger limits, on the exact unicycle kinematics."""

import math

import numpy as np
import pytest

import mjosc
from mjosc.theory import systems
from mjosc.errors import MjoscError
from mjosc.theory.lyapunov import scaled
from mjosc.unicycle import parking
from mjosc.unicycle.parking import ParkingController, plan_parking, time_to_tolerance
from mjosc.unicycle.limits import TURTLEBOT3_BURGER, unicycle_accelerations, unicycle_velocities

START = (1.0, 1.0, 0.5)
QUICK = dict(windows=(4, 16), frequencies=(1,), max_evaluations=120)  # a small search, seconds


@pytest.fixture(scope="module")
def quick_plan():
    return plan_parking(START, **QUICK)


def test_plan_is_exact_within_the_limits_and_fast(quick_plan):
    plan = quick_plan
    assert plan.predicted_time <= 20.0 and plan.predicted_time <= plan.total_time + 1e-12
    point = np.asarray(mjosc.unicycle.coords.pose_to_brockett(START))
    for interval in plan.intervals:
        np.testing.assert_allclose(interval.start, point, atol=1e-12)
        point = interval.control.endpoint(interval.start)
        np.testing.assert_allclose(point, interval.target, atol=1e-12)
        assert np.abs(interval.control(np.array([0.0, interval.duration]))).max() < 1e-12  # at rest at t_j
    np.testing.assert_allclose(point, 0.0, atol=1e-12)
    t, x, u, du = plan.sample(2001)
    v, w = unicycle_velocities(x, u)
    dv, dw = unicycle_accelerations(x, u, du)
    limits = TURTLEBOT3_BURGER
    assert np.max(np.abs(v) + 0.5 * limits.track * np.abs(w)) <= 0.95 * limits.wheel_speed_max * (1 + 1e-3)
    assert np.max(np.abs(dv)) <= 0.95 * limits.linear_acceleration_max * (1 + 1e-3)
    assert np.max(np.abs(dw)) <= 0.95 * limits.angular_acceleration_max * (1 + 1e-3)


def test_one_deadbeat_s1_interval_is_the_generic_time_scaling():
    plan = plan_parking(START, intervals=(1,), windows=(0,), frequencies=(1,), k_signs=(None,), branches=("min",),
                        accelerations=False)
    fb = mjosc.OscillatingFeedback(systems.brockett(), 1.0, V=scaled(1.0), branch="min",
                                   bounds=TURTLEBOT3_BURGER.bounds(accelerations=False), margin=0.95,
                                   bound_samples=513)
    tr = mjosc.simulate(systems.brockett(), fb, mjosc.unicycle.coords.pose_to_brockett(START), 30.0)
    assert tr.stretch[0] == pytest.approx(plan.intervals[0].duration, rel=1e-12)
    assert np.abs(tr.sample_x[1]).max() < 1e-12
    assert 18.0 < plan.predicted_time < 19.5


@pytest.mark.parametrize("window,frequency,k_sign,branch", [(16, 1, -1, "-"), (2, 2, -1, "-"), (2, 1, None, "min"),
                                                        (4, 1, 1, "+")])
def test_limited_interval_tables_are_the_exact_path(window, frequency, k_sign, branch):
    """The controller's per-interval prediction (precomputed basis tables, q-polynomial) is the closed form:
    the same path, inputs and rates as IntervalControl to 1e-12, the planner's duration, the endpoint exact."""
    x_start, x_end = np.array([0.5, 1.357, -1.475]), np.array([1.074, 1.3e-5, -1.7e-6])
    samples = 257
    limits, options = TURTLEBOT3_BURGER, dict(margin=0.95, accelerations=True, eps_min=1e-6)
    control = parking.limited_interval(x_start, x_end, window=window, frequency=frequency, k_sign=k_sign,
                                       branch=branch, limits=limits, samples=samples, **options)
    np.testing.assert_allclose(control.endpoint(x_start), x_end, atol=1e-12)
    nominal = control.stretched(1.0 / control.eps)  # back to eps = 1, where the tables live
    linear, areas = parking._basis_on_grid(window, control.design["k"], samples)
    q = np.array([*control.design["v"], control.design["a"]])
    tau = np.linspace(0.0, 1.0, samples)
    exact_path = nominal.path(x_start, tau)
    values = (q @ linear.reshape(3, -1)).reshape(-1, 6)
    np.testing.assert_allclose(values[:, :2], nominal(tau), atol=1e-12)
    np.testing.assert_allclose(values[:, 2:4], nominal.rate(tau), atol=1e-11)
    np.testing.assert_allclose(values[:, 4:], exact_path[:, :2] - x_start[:2], atol=1e-12)
    np.testing.assert_allclose(q @ (areas @ q), exact_path[:, 2] - x_start[2] - x_start[1] * values[:, 4]
                               + x_start[0] * values[:, 5], atol=1e-12)
    evaluator = parking._Evaluator(limits, 0.95, True, (window,), (frequency,), (np.sign(control.design["k"]),),
                                   (branch,), samples, 1e-6)
    durations, _ = evaluator.durations(x_start[None], x_end[None])
    assert control.eps == pytest.approx(durations[0, 0], rel=1e-12)
    # the stretched interval keeps the peaks within margin x limits, one of them at it
    t = np.linspace(0.0, control.eps, 2001)
    v, w = unicycle_velocities(control.path(x_start, t), control(t))
    assert np.max(np.abs(v) + 0.5 * limits.track * np.abs(w)) <= 0.95 * limits.wheel_speed_max * (1 + 1e-3)


def test_controller_tabulates_its_bases_before_the_first_interval():
    """After the first command no interval fills a basis table: the per-interval cost stays the q-polynomial."""
    parking._basis_on_grid.cache_clear()
    controller = ParkingController(eps=0.5, window=4)
    pose = np.array([0.02, -0.01, 0.03])  # near the goal: short intervals
    controller.command(0.0, pose)
    filled = parking._basis_on_grid.cache_info()
    assert filled.misses == 2  # window 4, k = +1 and -1
    for i in range(1, 200):  # intervals from a pose that wanders
        controller.command(0.05 * i, pose * np.cos(i))
    assert len(controller.interval_starts) >= 5
    assert parking._basis_on_grid.cache_info().misses == filled.misses


def _unicycle_step(pose, v, w, dt):
    x, y, th = pose
    if abs(w) > 1e-12:
        return np.array([x + v / w * (math.sin(th + w * dt) - math.sin(th)),
                         y - v / w * (math.cos(th + w * dt) - math.cos(th)), th + w * dt])
    return np.array([x + v * dt * math.cos(th), y + v * dt * math.sin(th), th])


@pytest.mark.parametrize("start,goal", [(START, (0.0, 0.0, 0.0)), ((0.2, -0.5, 2.5), (0.6, 0.3, -0.4))])
def test_controller_respects_wheel_and_acceleration_limits(start, goal):
    controller = ParkingController(goal, plan_options=QUICK)
    dt, pose = 1 / 30, np.array(start, float)
    commands, poses = [], []
    for i in range(int(25 / dt)):
        v, w = controller.command(i * dt, pose)
        commands.append((v, w))
        poses.append(pose)
        pose = _unicycle_step(pose, v, w, dt)
    commands, poses = np.array(commands), np.array(poses)
    limits = TURTLEBOT3_BURGER
    assert np.max(np.abs(commands[:, 0]) + 0.5 * limits.track * np.abs(commands[:, 1])) <= limits.wheel_speed_max
    rates = np.abs(np.diff(np.vstack([[0.0, 0.0], commands]), axis=0)) / dt  # from rest
    assert rates[:, 0].max() <= limits.linear_acceleration_max
    assert rates[:, 1].max() <= limits.angular_acceleration_max
    in_goal = mjosc.unicycle.coords.to_goal_frame(poses, goal)
    reached = time_to_tolerance(np.arange(len(poses)) * dt, np.hypot(in_goal[:, 0], in_goal[:, 1]),
                                mjosc.unicycle.coords.wrap_angle(in_goal[:, 2]))
    assert reached <= 1.1 * controller.predicted_time + dt
    assert np.hypot(*in_goal[-1, :2]) < 1e-6


def test_time_to_tolerance_definition():
    t = np.arange(5.0)
    assert time_to_tolerance(t, [1, 0, 1, 0, 0], [0, 0, 0, 0, 0], 0.5, 0.1) == 3.0
    assert time_to_tolerance(t, [0, 0, 0, 0, 0], [0, 0, 0, 0, 0.5], 0.5, 0.1) == math.inf
    assert time_to_tolerance(t, [0] * 5, [0] * 5) == 0.0


def test_bad_parking_options():
    with pytest.raises(MjoscError, match="waypoints"):
        plan_parking(START, waypoints="any")
    with pytest.raises(MjoscError, match="jumps"):
        plan_parking(START, windows=(0,))
    with pytest.raises(MjoscError, match="DiffDriveLimits"):
        plan_parking(START, limits=0.22)
    with pytest.raises(MjoscError, match="continuous"):
        ParkingController(plan_options={"windows": (0,)})
    with pytest.raises(MjoscError, match="finite"):
        ParkingController().command(0.0, [np.nan, 0, 0])


def test_a_subnormal_displacement_gets_a_finite_negligible_control():
    """A predicted path can end a subnormal x3 away from the goal (alpha delta underflows there): its
    interval is a control of amplitude ~1e-162, not NaN (the realistic disk's base-eps run hit it; the
    sign of k is now taken from the signs of alpha and delta, smooth_controls.steer_batch)."""
    from mjosc.unicycle.parking import windowed_control

    for k_sign in (None, 1, -1):
        control = windowed_control(np.array([0.0, 0.0, -5e-324]), np.zeros(3), 4, 1, k_sign, "min")
        assert abs(control.design["a"]) < 1e-150 and np.max(np.abs(control.design["v"])) < 1e-150
        assert np.all(np.isfinite(control.coefficients)) and np.max(np.abs(control.coefficients)) < 1e-150
