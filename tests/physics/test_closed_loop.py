"""MuJoCo robots in closed loop from sensors, against the exact kinematic twin."""

import json
import math

import mujoco
import numpy as np
import pytest

from mjosc.cli import main as cli_main
from mjosc.errors import MjoscError
from mjosc.physics.closed_loop import METRIC_KEYS, run_closed_loop, run_closed_loops
from mjosc.unicycle.limits import choose_gamma_eps, kinematic_peaks
from mjosc.physics.robots import PRESETS, ROBOTS, make_robot
from mjosc.physics.robots.base import asset_path

START = (1.0, 1.0, 0.5)


@pytest.fixture(scope="module")
def disk_runs():
    """The standard disk runs (ideal preset, T = 20 s from (1, 1, 0.5)), shared by several tests."""
    return {eps: run_closed_loop("disk", start=START, eps=eps, duration=20.0) for eps in (0.5, 1.0)}


@pytest.mark.parametrize("name", sorted(ROBOTS))
@pytest.mark.parametrize("preset", PRESETS)
def test_scene_loads_from_the_package_with_named_cameras_and_sensors(name, preset):
    robot = make_robot(name, preset=preset)
    with asset_path(robot.scene_file) as scene:  # the installed package's, or a bare checkout's assets/
        assert scene.is_file()
    m = robot.model
    for camera in ("track", "overview"):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera) >= 0
    for sensor in ("axle_pos", "axle_quat", "axle_vel", "axle_gyro"):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, sensor) >= 0
    assert m.opt.timestep == robot.timestep
    if preset == "realistic":
        assert robot.v_max > 0 and (robot.w_max or getattr(robot, "steer_max", 0)) > 0  # the car steers by angle
        assert np.all(m.actuator_ctrllimited == 1)
    else:
        assert robot.v_max is None and robot.w_max is None


def test_diffdrive_has_turtlebot_dimensions_and_both_chassis():
    free = make_robot("diffdrive", preset="realistic")
    planar = make_robot("diffdrive", preset="ideal")
    assert (free.chassis, planar.chassis) == ("free", "planar")
    for robot in (free, planar):
        assert robot.radius == pytest.approx(0.033)
        assert robot.track == pytest.approx(0.16)
    assert (free.v_max, free.w_max) == (0.22, 2.84)
    assert free.model.nq == 9 and planar.model.nq == 6


def test_unknown_names_raise_with_the_valid_choices():
    with pytest.raises(MjoscError, match="disk, diffdrive, car"):
        make_robot("truck")
    with pytest.raises(MjoscError, match="ideal, realistic"):
        make_robot("disk", preset="perfect")
    with pytest.raises(MjoscError, match="free, planar"):
        make_robot("diffdrive", chassis="floating")


@pytest.mark.parametrize(
    "name,options", [("disk", {}), ("diffdrive", {"chassis": "free"}), ("diffdrive", {"chassis": "planar"})]
)
def test_pose_is_read_from_sensors_and_commands_are_clipped(name, options):
    robot = make_robot(name, preset="realistic", **options)
    data = robot.make_data()
    robot.set_pose(data, (0.3, -0.2, 2.9), v=0.1, w=-0.5)
    data.qpos[:] = np.nan  # the pose must come from sensordata, not qpos
    x, y, th = robot.read_pose(data)
    assert (x, y, th) == pytest.approx((0.3, -0.2, 2.9), abs=1e-9)
    forward, lateral, yaw_rate = robot.read_velocity(data)
    assert (forward, lateral, yaw_rate) == pytest.approx((0.1, 0.0, -0.5), abs=1e-9)
    v, w, saturated = robot.command(data, 10.0, -0.1)
    assert saturated and np.allclose(data.ctrl, robot.ctrl_matrix @ [v, w])
    assert np.all(np.abs(data.ctrl) <= robot.model.actuator_ctrlrange[:, 1] + 1e-12)  # MuJoCo clips no further
    if robot.wheel_speed_max is None:
        assert (v, w) == (robot.v_max, -0.1)
    else:  # the box, then each wheel's rim-speed limit, as the servos' velocity limit does
        assert v == pytest.approx(0.216) and w == pytest.approx(-0.05)
        assert abs(v) + robot.track / 2 * abs(w) == pytest.approx(robot.wheel_speed_max)
    assert robot.command(data, 0.01, 0.02)[2] is False


@pytest.mark.parametrize(
    "name,options", [("disk", {}), ("diffdrive", {"chassis": "free"}), ("diffdrive", {"chassis": "planar"})]
)
def test_sixty_seconds_of_closed_loop_without_warnings_or_nan(name, options):
    run = run_closed_loop(name, start=START, eps=1.0, duration=60.0, robot_options=options)
    m = run.metrics
    assert set(m) == set(METRIC_KEYS)
    json.dumps(m)  # JSON-serializable
    assert m["warnings"] == {} and run.failure is None
    assert np.all(np.isfinite(run.qpos)) and np.all(np.isfinite(run.pose))
    assert m["converged"] and m["final_brockett_norm"] < 1e-3
    # ideal preset: the contact keeps the no-slip constraint
    assert m["lateral_slip_rms"] <= 5e-3
    assert run.t[0] == 0.0 and run.t[-1] == pytest.approx(60.0)
    assert np.allclose(np.diff(run.t), 0.01)


def test_disk_follows_the_kinematic_model(disk_runs):
    for eps, run in disk_runs.items():
        m = run.metrics
        assert m["interval_prediction_error_max"] <= 0.01, eps
        assert m["lateral_slip_rms"] <= 5e-3
        assert m["max_deviation"]["position"] <= 0.1
        assert m["saturation_fraction"] == 0.0
    assert disk_runs[0.5].metrics["final_brockett_norm"] <= 1e-3



@pytest.mark.parametrize("start, eps", [((0.0, 2.0, 0.0), 0.5), ((0.5, -1.8, -3.0), 1.0)])
def test_ideal_disk_predicts_every_interval_to_half_a_centimetre_2_m_away(start, eps):
    # the two worst starts of scripts/ideal_disk_study.py's 16 runs under the old preset (9.49 and
    # 2.64 cm); with friction 100, kv 20 / 150 and v at each period's midpoint they give 0.23 and
    # 0.07 cm, with the largest errors in the first intervals (v at the period's start: 0.62 and 1.63 cm)
    run = run_closed_loop("disk", start=start, eps=eps, duration=2.0)
    errors = run.interval_prediction_error
    assert len(errors) >= 2 and run.failure is None
    assert errors.max() <= 0.005


def test_record_follows_the_contract_and_the_twin_is_exact(disk_runs):
    run = disk_runs[0.5]
    n = len(run.t)
    assert run.qpos.shape == (n, run.robot.model.nq)
    for array in (run.pose, run.twin_pose, run.brockett, run.twin_brockett):
        assert array.shape == (n, 3)
    assert run.command.shape == run.applied.shape == (n, 2)
    # the twin starts where MuJoCo starts and, V = |x|^2/2 with gamma eps = 1/2, halves |x| every interval
    np.testing.assert_allclose(run.twin_pose[0], run.pose[0], atol=1e-9)
    norms = np.linalg.norm(run.twin_brockett, axis=1)
    every_interval = norms[:: int(round(run.eps * 100))][:10]
    np.testing.assert_allclose(every_interval, norms[0] * 0.5 ** np.arange(10), rtol=1e-9)
    # replaying qpos reproduces the recorded (sensor) pose
    data = run.robot.make_data()
    for i in (0, n // 3, n - 1):
        data.qpos[:] = run.qpos[i]
        mujoco.mj_forward(run.robot.model, data)
        x, y, th = run.robot.read_pose(data)
        assert (x, y) == pytest.approx(tuple(run.pose[i, :2]), abs=1e-9)
        assert math.remainder(th - run.pose[i, 2], 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_a_nonzero_goal_with_heading_wrapped_once():
    goal = (1.0, -0.5, 2.0)
    run = run_closed_loop("disk", start=(0.2, 0.5, -2.5), goal=goal, eps=0.5, duration=12.0)
    # the start heading -2.5 is 4.5 rad from the goal's: wrapped once to 4.5 - 2 pi
    assert run.brockett[0, 0] == pytest.approx(-4.5 + 2 * math.pi, abs=1e-6)
    assert run.metrics["converged"]
    np.testing.assert_allclose(run.pose[-1, :2], goal[:2], atol=0.01)
    assert math.remainder(run.pose[-1, 2] - goal[2], 2 * math.pi) == pytest.approx(0.0, abs=0.02)


def test_accelerations_start_from_the_rolling_start_not_from_rest():
    # _place starts the disk rolling with the t = 0 command (|w| 2.08 rad/s): the first difference
    # is from it, not from rest (which read 2.08 / 2 ms = 1042 rad/s^2); within the first interval
    # the commands change at most about 16 /s^2 (measured 15.6 m/s^2, 16.2 rad/s^2)
    single = run_closed_loop("disk", start=START, eps=1.0, duration=0.5)
    batched = run_closed_loops("disk", starts=[START], eps=1.0, duration=0.5)[0]
    for m in (single.metrics, batched.metrics):
        assert m["peak_w"] > 2.0
        assert m["peak_dv_dt"] < 20.0 and m["peak_dw_dt"] < 20.0


def test_saturation_is_reported_and_commands_stay_within_limits():
    robot = make_robot("disk", v_max=0.8, w_max=1.5)
    run = run_closed_loop(robot, start=START, eps=1.0, duration=4.3, limits="clip")  # ends inside an interval
    assert run.t[-1] == pytest.approx(4.3)
    assert run.interval_prediction_error.shape == (4,)  # full intervals only
    frac = run.metrics["saturation_fraction"]
    assert 0.05 < frac < 1.0
    assert np.all(np.abs(run.applied[:, 0]) <= 0.8) and np.all(np.abs(run.applied[:, 1]) <= 1.5)
    assert np.max(np.abs(run.command[:, 0])) > 0.8
    clipped = np.any(run.command != run.applied, axis=1)
    assert clipped.mean() == pytest.approx(frac, abs=0.05)


def test_a_bad_acceleration_reset_fails_the_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    # explicit Euler with an absurdly stiff velocity servo: MuJoCo finds a bad qacc and resets
    robot = make_robot("disk")
    robot.model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    robot.model.actuator_gainprm[:, 0] = 1e3
    robot.model.actuator_biasprm[:, 2] = -1e3
    run = run_closed_loop(robot, start=START, eps=1.0, duration=3.0)
    m = run.metrics
    assert m["warnings"].get("mjWARN_BADQACC", 0) >= 1
    assert m["converged"] is False
    assert "bad acceleration" in run.failure and run.warning_messages
    # the record stops before the reset: no state of the reset simulation (robot back at the origin) in it
    assert run.t[-1] < 3.0
    assert np.all(np.hypot(run.pose[:, 0], run.pose[:, 1]) > 1.0)
    assert m["final_pose_error"]["position"] > 1.0
    assert "FAILED" in run.summary()
    assert list(tmp_path.iterdir()) == []  # MuJoCo's warning went to the record, not to MUJOCO_LOG.TXT


def test_classical_mode_runs_against_a_classical_twin():
    run = run_closed_loop("disk", start=START, eps=0.5, duration=3.0, mode="classical")
    m = run.metrics
    assert run.mode == "classical" and run.branch == "+"
    assert m["warnings"] == {}
    assert m["max_deviation"]["position"] <= 0.02
    assert m["interval_prediction_error_max"] <= 0.01
    assert np.linalg.norm(run.brockett[-1]) < 0.2 * np.linalg.norm(run.brockett[0])


def test_realistic_diffdrive_converges_within_the_turtlebot_limits():
    choice = choose_gamma_eps(START, v_max=0.22, w_max=2.84)
    assert choice.v_peak <= 0.8 * 0.22 and choice.w_peak <= 0.8 * 2.84
    # the prediction is the closed form's: the full-horizon peaks agree
    v, w = kinematic_peaks(START, eps=choice.eps, gamma=choice.gamma)
    assert (v, w) == pytest.approx((choice.v_peak, choice.w_peak))
    robot = make_robot("diffdrive", preset="realistic")
    run = run_closed_loop(robot, start=START, eps=choice.eps, gamma=choice.gamma, duration=3 * choice.eps + 2,
                          limits="clip")
    m = run.metrics
    assert m["converged"] and m["warnings"] == {}
    assert m["saturation_fraction"] == 0.0
    assert np.max(np.abs(run.command[:, 0])) <= 0.22 and np.max(np.abs(run.command[:, 1])) <= 2.84
    # the robot's measured motion stays within the limits too (10 ms records)
    dt = np.diff(run.t)[:, None]
    speed = np.hypot(*np.diff(run.pose[:, :2], axis=0).T) / dt[:, 0]
    turn = np.abs(np.diff(run.pose[:, 2])) / dt[:, 0]
    assert speed.max() <= 0.22 and turn.max() <= 2.84


def test_bad_run_inputs_raise():
    with pytest.raises(MjoscError, match="whole number of physics steps"):
        run_closed_loop("disk", start=START, eps=0.3333, duration=1.0)
    with pytest.raises(MjoscError, match="eps"):
        run_closed_loop("disk", start=START, eps=0.0, duration=1.0)
    with pytest.raises(MjoscError, match="start"):
        run_closed_loop("disk", start=(1.0, float("nan"), 0.0), eps=0.5, duration=1.0)
    with pytest.raises(MjoscError, match="mode"):
        run_closed_loop("disk", start=START, eps=0.5, duration=1.0, mode="fast")
    with pytest.raises(MjoscError, match="v_max"):
        choose_gamma_eps(START, v_max=-1.0, w_max=1.0)


def test_cli_run_prints_the_metrics_as_json(capsys):
    argv = ["run", "--robot", "disk", "--start", "0.5,0.5,0.3", "--eps", "0.5", "--duration", "2", "--json"]
    assert cli_main(argv) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert list(metrics) == list(METRIC_KEYS)
    assert cli_main(["run", "--robot", "diffdrive", "--preset", "realistic", "--start", "0.3,0.2,0.1",
                     "--fit-limits", "--duration", "1"]) == 0
    assert "converged" in capsys.readouterr().out


@pytest.mark.parametrize("argv,needle", [
    (["--start", "1,1", "--eps", "1"], "--start"),
    (["--start", "1,1,0", "--eps", "nan"], "--eps"),
    (["--start", "1,1,0", "--eps", "0.3333"], "whole number"),
    (["--start", "1,1,0"], "--eps is required"),
])
def test_cli_run_bad_input_exits_2_with_one_line(capsys, argv, needle):
    assert cli_main(["run", "--robot", "disk", "--duration", "1", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err
