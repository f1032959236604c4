"""The robots themselves: assets, the TurtleBot3 preset, physical slip, command latency, pose sensing."""

import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from mjosc.errors import MjoscError
from mjosc.physics.robots import ROBOTS, CommandQueue, PoseSensing, make_robot
from mjosc.physics.robots.base import load_model


def drive(robot, profile, duration, data=None, sensing_every=None):
    """Open-loop run holding profile(t) over each command period; returns sensordata rows (after 1 s)."""
    data = robot.make_data() if data is None else data
    robot.set_pose(data, (0.0, 0.0, 0.0), v=profile(0.0)[0], w=profile(0.0)[1])
    hold = int(round(robot.control_dt / robot.timestep))
    rows = []
    for k in range(0, int(round(duration / robot.timestep)), hold):
        robot.command(data, *profile(k * robot.timestep))
        mujoco.mj_step(robot.model, data, hold)
        rows.append(data.sensordata.copy())
    return np.array(rows)[int(1.0 / robot.control_dt):]


def smooth(t):  # within the rim-speed limit and both acceleration limits
    return 0.06 + 0.06 * math.sin(0.7 * t), 1.2 * math.sin(0.9 * t)


def test_realistic_diffdrive_is_a_turtlebot3_burger():
    robot = make_robot("diffdrive", preset="realistic")
    m = robot.model
    assert (robot.radius, robot.track) == pytest.approx((0.033, 0.16))
    assert sum(m.body_mass) == pytest.approx(1.0)
    assert robot.wheel_speed_max == 0.22 and (robot.accel_max, robot.alpha_max) == (2.5, 3.2)
    assert robot.latency_periods == 1 and 1 / robot.control_dt == pytest.approx(30, rel=0.05)
    assert np.all(m.actuator_forcerange == [[-1.5, 1.5]] * 2) and np.all(m.actuator_forcelimited)
    np.testing.assert_allclose(m.actuator_ctrlrange[:, 1], 0.22 / 0.033)
    # 2.84 rad/s in place is the same rim limit
    assert robot.clip_command(0.0, 2.84)[2] and not robot.clip_command(0.0, 2.7)[2]


def test_planar_chassis_is_made_from_the_one_mjcf():
    free, planar = (make_robot("diffdrive", preset="realistic", chassis=c) for c in ("free", "planar"))
    names = [planar.model.joint(i).name for i in range(planar.model.njnt)]
    assert names == ["slide_x", "slide_y", "slide_z", "yaw", "left_wheel", "right_wheel"]
    assert free.model.ngeom == planar.model.ngeom and free.model.nsensor == planar.model.nsensor
    assert load_model("diffdrive/diffdrive.xml").nq == 9  # the file itself: the free chassis


def test_assets_load_from_a_bare_checkout(repo_root):
    code = ("import sys; sys.path.insert(0, '.'); from mjosc.physics.robots.base import load_model; "
            "print(load_model('rolling_disk/scene.xml').ngeom)")
    out = subprocess.run([sys.executable, "-c", code], cwd=repo_root, capture_output=True, text=True, check=True)
    assert int(out.stdout) == 5


def test_within_the_limits_the_realistic_robots_barely_slip():
    robot = make_robot("diffdrive", preset="realistic")
    lateral, longitudinal = robot.slip_arrays(drive(robot, smooth, 8.0))
    assert math.sqrt(np.mean(lateral**2)) <= 5e-3  # measured 0.4 mm/s
    assert math.sqrt(np.mean(longitudinal**2)) <= 5e-3  # measured 0.7 mm/s
    # the same command jumping every second (as eq. S1 does at each t_j) stays small: the geared rotor
    jumps = lambda t: ((-0.1, 0.9), (0.12, -1.2), (0.0, 1.1), (0.1, 0.0))[int(t) % 4]  # noqa: E731
    lateral, _ = robot.slip_arrays(drive(robot, jumps, 8.0))
    assert math.sqrt(np.mean(lateral**2)) <= 5e-3


def test_slip_appears_where_friction_runs_out():
    # the limit turn needs v w = 0.15 m/s^2 sideways: friction 0.01 gives 0.098
    turn = lambda t: (0.11, 1.375)  # noqa: E731
    grip = make_robot("diffdrive", preset="realistic")
    ice = make_robot("diffdrive", preset="realistic", friction=0.01)
    slip = [math.sqrt(np.mean(r.slip_arrays(drive(r, turn, 4.0))[0] ** 2)) for r in (grip, ice)]
    assert slip[0] <= 2e-3 and slip[1] >= 10 * slip[0]
    # a sharp turn (full speed ahead, then full turn in place) on friction 0.05 skids the wheels
    sharp = lambda t: (0.22, 0.0) if t < 2.0 else (0.0, 2.75)  # noqa: E731
    skid = [np.max(np.abs(r.slip_arrays(drive(r, sharp, 3.0))[1]))
            for r in (grip, make_robot("diffdrive", preset="realistic", friction=0.05))]
    assert skid[1] >= 0.05 and skid[1] >= 5 * skid[0]


def disk_smooth(t):  # within the disk's 2 m/s, 8 rad/s and friction 1's 9.8 m/s^2
    return 0.5 + 0.5 * math.sin(0.7 * t), 3.0 * math.sin(0.9 * t)


def test_realistic_disk_barely_slips_within_the_limits():
    robot = make_robot("disk", preset="realistic")
    lateral, _ = robot.slip_arrays(drive(robot, disk_smooth, 6.0))
    assert math.sqrt(np.mean(lateral**2)) <= 5e-3  # measured 1.8 mm/s (15 mm/s before the friction pair)
    # the steady turn v = 1 m/s, w = 4 rad/s: the creep left is about v w timestep = 4 mm/s
    lateral, _ = robot.slip_arrays(drive(robot, lambda t: (1.0, 4.0), 3.0))
    assert math.sqrt(np.mean(lateral**2)) <= 5e-3  # measured 3.9 mm/s (41 mm/s before)


def test_realistic_disk_slides_where_friction_runs_out():
    # the turn needs v w = 4 m/s^2 sideways: friction 0.5 gives 4.9 m/s^2, friction 0.3 only 2.9
    turn = lambda t: (1.0, 4.0)  # noqa: E731
    grip, ice = (make_robot("disk", preset="realistic", friction=f) for f in (0.5, 0.3))
    held, slid = (math.sqrt(np.mean(r.slip_arrays(drive(r, turn, 3.0))[0] ** 2)) for r in (grip, ice))
    assert held <= 5e-3 and slid >= 0.1  # measured 3.9 mm/s and 0.48 m/s


@pytest.mark.parametrize("name", ["disk", "diffdrive", "car"])
def test_slip_from_readings_is_slip_bit_for_bit(name):
    """The float hot path of the envs against Robot.slip's arrays: random readings with the wheels'
    magnitudes tied, signed zeros and NaNs (np.argmax: the first maximum, NaN counting as one)."""
    robot = make_robot(name, preset="realistic")
    data = robot.make_data()
    rng = np.random.default_rng(3)
    specials = [0.0, -0.0, np.nan, 1.0, -1.0]
    for k in range(400):
        row = rng.normal(0.0, 2.0, data.sensordata.shape)
        if k % 3 == 0:  # special values on a few entries
            picks = rng.integers(0, row.size, 4)
            row[picks] = rng.choice(specials, 4)
        data.sensordata[:] = row
        got, want = robot.slip_from_readings(row.tolist()), robot.slip(data)
        assert np.array(got).tobytes() == np.array(want).tobytes(), (k, got, want)
    if name == "diffdrive":  # both wheels slipping equally, once per sign: the left wheel's (argmax's tie)
        for left_rate, right_rate in ((2.0, -2.0), (-2.0, 2.0)):
            data.sensordata[:] = 0.0
            data.sensordata[robot.left_rate_adr], data.sensordata[robot.right_rate_adr] = left_rate, right_rate
            got = robot.slip_from_readings(data.sensordata.tolist())
            assert got == robot.slip(data) and got[1] == -robot.radius * left_rate


def test_command_queue_applies_the_previous_periods_command():
    robot = make_robot("diffdrive", preset="realistic")
    data = robot.make_data()
    queue = robot.command_queue()
    assert isinstance(queue, CommandQueue) and queue.latency_periods == 1
    queue.reset(0.05, 0.0)
    assert queue.command(data, 0.1, 0.5) == (0.05, 0.0, False)
    assert queue.command(data, 0.2, 0.0)[:2] == (0.1, 0.5)
    np.testing.assert_allclose(data.ctrl, robot.ctrl_for(0.1, 0.5))
    assert robot.command_queue(0).command(data, 0.01, 0.0)[:2] == (0.01, 0.0)
    with pytest.raises(MjoscError, match="latency_periods"):
        robot.command_queue(-1)


def test_odometry_drifts_little_on_a_short_straight_run():
    robot = make_robot("diffdrive", preset="realistic")
    robot.sensing = PoseSensing(kind="odometry", seed=3)
    data = robot.make_data()
    robot.set_pose(data, (0.5, -0.2, 0.3), v=0.15)
    robot.reset_sensing(data)
    hold = int(round(robot.control_dt / robot.timestep))
    for k in range(1, 60):  # 2 s at 0.15 m/s: 0.3 m
        robot.command(data, 0.15, 0.0)
        mujoco.mj_step(robot.model, data, hold)
        measured = robot.measure_pose(data, k * hold * robot.timestep)
    truth = robot.read_pose(data)
    assert math.hypot(truth[0] - 0.5, truth[1] + 0.2) > 0.25
    # measured 2.1 mm: the tyre contact sinks a little, so the rolling radius is below 0.033 m
    assert math.hypot(measured[0] - truth[0], measured[1] - truth[1]) <= 0.01 * 0.3
    assert abs(measured[2] - truth[2]) <= 5e-3  # 2 s of a 1e-3 rad/s bias plus noise
    assert measured != pytest.approx(truth, abs=1e-9)  # an estimate, not the ground truth


def test_pose_noise_has_the_given_statistics_and_latency_delays_it():
    robot = make_robot("disk", preset="realistic")
    data = robot.make_data()
    robot.set_pose(data, (1.0, 2.0, 0.5))
    robot.sensing = PoseSensing(noise_position=0.01, noise_heading=0.02, seed=1)
    robot.reset_sensing(data)
    samples = np.array([robot.measure_pose(data, 0.01 * k) for k in range(4000)])
    np.testing.assert_allclose(samples.mean(axis=0), (1.0, 2.0, 0.5), atol=1.5e-3)
    np.testing.assert_allclose(samples.std(axis=0), (0.01, 0.01, 0.02), rtol=0.05)
    robot.sensing = PoseSensing(latency_periods=2)
    robot.reset_sensing(data)
    first = robot.measure_pose(data, 0.0)
    robot.set_pose(data, (3.0, 0.0, 0.0))
    assert robot.measure_pose(data, 0.01) == first and robot.measure_pose(data, 0.02) == first
    assert robot.measure_pose(data, 0.03) == pytest.approx((3.0, 0.0, 0.0))
    robot.sensing = None
    assert robot.measure_pose(data, 0.0) == robot.read_pose(data)


def test_bad_sensing_and_robot_options_raise():
    with pytest.raises(MjoscError, match="kind"):
        PoseSensing(kind="gps")
    with pytest.raises(MjoscError, match="noise_position"):
        PoseSensing(noise_position=-1.0)
    with pytest.raises(MjoscError, match="friction"):
        make_robot("diffdrive", friction=0.0)
    with pytest.raises(MjoscError, match="reset"):
        PoseSensing().measure(None, 0.0)


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_an_unknown_robot_option_is_named_with_the_valid_ones(name):
    # the diff drive and the car pass **options on to Robot: their check walks the constructors
    with pytest.raises(MjoscError, match=r"bogus is not an option of the \w+ robot \(its options: .*timestep"):
        make_robot(name, bogus=1)
    if name != "disk":
        with pytest.raises(MjoscError, match=r"its options: chassis, .*friction"):
            make_robot(name, bogus=1)


def test_a_variant_replaces_one_preset_and_keeps_the_class():
    from mjosc.physics.robots import RollingDisk

    params = dict(RollingDisk.PRESET_TABLE["ideal"], friction=20.0)
    variant = RollingDisk.variant("ideal", params, noslip_iterations=3)
    assert isinstance(variant, RollingDisk) and variant.params["friction"] == 20.0
    assert variant.model.opt.noslip_iterations == 3 and variant.model.pair_friction[0, 0] == 20.0
    assert RollingDisk(preset="ideal").params["friction"] == RollingDisk.PRESET_TABLE["ideal"]["friction"] != 20.0
