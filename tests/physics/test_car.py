"""The MuJoCo car: model, commands, sensing, its closed loop against the kinematic twin, the CLI."""

import json
import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from mjosc import systems
from mjosc.cli import main
from mjosc.errors import MjoscError
from mjosc.physics.car_loop import CAR_METRIC_KEYS, car_twin_path, run_car_loop
from mjosc.physics.closed_loop import run_closed_loop
from mjosc.physics.robots import ROBOTS, make_robot
from mjosc.physics.stepping import advance

START = (0.4, 0.3, 0.3)


@pytest.fixture(scope="module")
def ideal_run():
    return run_car_loop("car", start=START, eps=2.0, duration=12.0)


def test_registered_and_geometry():
    car = make_robot("car")
    assert ROBOTS["car"] is type(car)
    assert (car.wheelbase, car.track, car.radius, car.steer_max) == pytest.approx((0.3, 0.24, 0.05, 0.5))
    assert car.chassis == "planar" and make_robot("car", preset="realistic").chassis == "free"
    assert car.model.body_mass.sum() == pytest.approx(2.0)


def test_electronic_differential_and_limits():
    car = make_robot("car", preset="realistic")
    left, right, steer = car.ctrl_for(1.0, 0.2)
    # each rear wheel at its own radius of the turn, R = L / tan(phi), about the same centre
    turn_radius = car.wheelbase / math.tan(0.2)
    assert right / left == pytest.approx((turn_radius + car.track / 2) / (turn_radius - car.track / 2))
    assert steer == 0.2
    v, phi, saturated = car.clip_command(10.0, 0.8)
    assert phi == car.steer_max and saturated
    assert np.max(np.abs(car.ctrl_for(v, phi)[:2])) * car.radius == pytest.approx(car.wheel_speed_max)
    with pytest.raises(MjoscError, match="w_max"):
        make_robot("car", w_max=1.0)


@pytest.mark.parametrize("preset, tolerance", [("ideal", 5e-4), ("realistic", 2e-2)])
def test_rolls_the_bicycle_models_circle(preset, tolerance):
    # ideal: 6e-5 m off the arc after 1 s at v = 1, phi = 0.2 (measured); realistic: 8 mm (soft contact)
    car = make_robot("car", preset=preset)
    data = car.make_data()
    car.set_state(data, (0.0, 0.0, 0.0, 0.2), v=1.0)
    np.testing.assert_allclose(car.read_state(data), [0, 0, 0, 0.2], atol=1e-12)
    assert np.abs(car.slip(data)).max() < 1e-9
    data.ctrl[:] = car.ctrl_for(1.0, 0.2)
    advance(car.model, data, int(round(1.0 / car.timestep)))
    radius = car.wheelbase / math.tan(0.2)
    heading = 1.0 / radius
    expected = (radius * math.sin(heading), radius * (1 - math.cos(heading)), heading, 0.2)
    np.testing.assert_allclose(car.read_state(data), expected, atol=tolerance)


def test_ideal_car_tracks_its_twin(ideal_run):
    run = ideal_run
    m = run.metrics
    assert tuple(m) == CAR_METRIC_KEYS
    assert m["converged"] and not m["warnings"] and run.failure is None
    # target: 5 mm per interval (measured 2.6 mm max, 1.2 mm rms; docs/robots.md)
    assert m["interval_prediction_error_max"] < 5e-3
    assert m["max_deviation"]["position"] < 0.1  # measured 4.8 cm
    assert len(run.interval_prediction_error) == 6
    assert run.brockett.shape == (len(run.t), 4) and run.state.shape == (len(run.t), 4)
    # the twin halves z every interval exactly; MuJoCo's z follows to within the errors above
    at_starts = np.searchsorted(run.t, 2.0 * np.arange(7))
    twin_norm = np.linalg.norm(run.twin_brockett[at_starts], axis=1)
    np.testing.assert_allclose(twin_norm[1:] / twin_norm[:-1], 0.5, rtol=1e-8)
    norm = np.linalg.norm(run.brockett[at_starts], axis=1)
    assert norm[-1] < 0.05 * norm[0]
    assert "final |z| (chained)" in run.summary()


def test_twin_is_the_exact_kinematic_car(ideal_run):
    run = ideal_run
    car, q0 = systems.kinematic_car(0.3), run.state[0]
    from scipy.integrate import solve_ivp
    from mjosc.physics.car_loop import car_feedback

    feedback = car_feedback(0.3, 2.0)
    times = np.array([0.7, 2.0, 3.3])
    exact = car_twin_path(feedback, q0, times)
    gains = feedback.gains(q0)
    sol = solve_ivp(lambda t, y: car.rhs(y, gains.control(t)), (0, 2.0), q0, method="DOP853", rtol=1e-11,
                    atol=1e-13, dense_output=True)
    np.testing.assert_allclose(exact[:2], sol.sol(times[:2]).T, atol=1e-8)
    np.testing.assert_allclose(systems.car_to_chained(exact[1], 0.3), 0.5 * systems.car_to_chained(q0, 0.3),
                               atol=1e-10)


def test_realistic_car_tracks_its_twin_at_a_larger_eps():
    # friction 1 on the rear wheels (57 % of the weight) limits the acceleration to about 5.6 m/s^2:
    # eps = 8 keeps the demand below it from 0.5 m (measured 4.7 mm per interval); eps = 4 slips (19 cm)
    run = run_car_loop("car", preset="realistic", start=START, eps=8.0, duration=48.0)
    assert run.failure is None and not run.metrics["warnings"]
    assert run.metrics["interval_prediction_error_max"] < 1e-2
    assert run.metrics["final_pose_error"]["position"] < 0.03


def test_accelerations_start_from_the_rolling_start_not_from_rest():
    # the car starts rolling with the t = 0 speed (3.56 m/s): from rest the first difference read
    # 3.56 m/s / 2 ms = 1.8e3 m/s^2; within the first interval the speed changes about 26 m/s^2
    m = run_car_loop("car", start=START, eps=2.0, duration=1.5).metrics
    assert m["peak_v"] > 3.0
    assert m["peak_dv_dt"] < 50.0 and m["peak_dw_dt"] < 20.0
    assert m["interval_lengths"] == [1.5]  # the interval started, as far as it ran


def test_interval_lengths_list_a_last_interval_cut_short_as_the_disks_do():
    car = run_car_loop("car", start=START, eps=1.0, duration=2.5).metrics["interval_lengths"]
    disk = run_closed_loop("disk", start=START, eps=1.0, duration=2.5).metrics["interval_lengths"]
    assert car == disk == [1.0, 1.0, 0.5]


def test_bad_input():
    with pytest.raises(MjoscError, match="pi/2"):
        run_car_loop("car", start=(0.4, 0.3, 2.0), eps=2.0, duration=2.0)
    with pytest.raises(MjoscError, match="gamma eps"):
        run_car_loop("car", start=START, eps=2.0, duration=2.0, gamma=1.0)
    with pytest.raises(MjoscError, match="steering"):
        run_car_loop("car", start=(0.4, 0.3, 0.3, 0.9), eps=2.0, duration=2.0)
    with pytest.raises(MjoscError, match="run_closed_loop"):
        run_car_loop("disk", start=START, eps=2.0, duration=2.0)
    with pytest.raises(MjoscError, match="branch"):
        run_car_loop("car", start=START, eps=2.0, duration=2.0, branch="max")


def test_cli_run_json(capsys):
    assert main(["run", "--robot", "car", "--start", "0.4,0.3,0.3", "--eps", "2", "--duration", "4", "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert "final_chained_norm" in metrics and metrics["interval_prediction_error_max"] < 5e-3


@pytest.mark.parametrize("extra, message", [
    (["--mode", "classical"], "--mode classical is not available for the car"),
    (["--fit-limits"], "--fit-limits is not available"),
    (["--start", "1,2"], "(x, y, theta) or (x, y, theta, phi)"),
])
def test_cli_bad_input_exits_2(extra, message):
    args = ["--robot", "car", "--start", "0.4,0.3,0.3", "--eps", "2", "--duration", "2", *extra]
    result = subprocess.run([sys.executable, "-m", "mjosc.cli", "run", *args], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2 and message in result.stderr and "Traceback" not in result.stderr


def test_render_a_short_gif(tmp_path):
    from mjosc.render.video import render_run

    run = run_car_loop("car", start=START, eps=2.0, duration=2.0, record_hz=20)
    path = render_run(run, tmp_path / "car.gif", fps=5, size=(320, 180), camera="fit", quiet=True)
    assert path.stat().st_size > 1000
    from PIL import Image

    with Image.open(path) as image:
        assert image.size == (320, 180) and image.n_frames == 11
    assert mujoco.mj_name2id(run.robot.model, mujoco.mjtObj.mjOBJ_SENSOR, "steer_angle") >= 0
