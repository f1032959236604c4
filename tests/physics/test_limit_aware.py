"""The limit-aware design on MuJoCo: the TurtleBot3 Burger parks within its limits, through command(t, pose)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mjosc.cli import main as cli_main
from mjosc.errors import MjoscError
from mjosc.physics import engine
from mjosc.physics.closed_loop import _spec, run_closed_loop
from mjosc.physics.control import SCALAR_MATH, make_kernel
from mjosc.physics.metrics import METRIC_KEYS
from mjosc.physics.robots import make_robot

QUICK = {"plan_options": dict(windows=(4, 16), frequencies=(1,), max_evaluations=120)}  # a small plan search
BURGER = dict(wheel=0.22, accel=2.5, alpha=3.2, slip=0.005)


def _assert_within_the_burger_limits(run):
    m = run.metrics
    assert m["warnings"] == {} and m["converged"]
    assert m["saturation_fraction"] == 0.0
    assert m["peak_wheel_speed"] <= BURGER["wheel"]
    assert m["peak_dv_dt"] <= BURGER["accel"] and m["peak_dw_dt"] <= BURGER["alpha"]
    assert m["lateral_slip_rms"] <= BURGER["slip"]
    # what the law commanded (before the robot's clip) stays within the rim limit too
    rim = np.abs(run.command[:, 0]) + 0.5 * run.robot.track * np.abs(run.command[:, 1])
    assert rim.max() <= BURGER["wheel"]


@pytest.fixture(scope="module")
def burger_run():
    return run_closed_loop("diffdrive", preset="realistic", start=(1.0, 1.0, 0.5), duration=16.0,
                           controller_options=QUICK)


def test_the_burger_parks_within_its_limits_fast(burger_run):
    run, m = burger_run, burger_run.metrics
    assert run.limits == "fit" and list(m) == list(METRIC_KEYS)
    _assert_within_the_burger_limits(run)
    assert m["time_to_tolerance"] <= 18.7  # below the one time-scaled deadbeat interval of the issue
    assert m["time_to_tolerance"] <= 1.25 * m["predicted_time"]
    # intervals: the plan's, then re-planned from the measured pose; reported as started
    # each interval runs its planned length, rounded up to the next control period
    overrun = np.diff(run.controller.interval_starts) - np.asarray(m["interval_lengths"][:-1])
    assert np.all(overrun >= -1e-9) and np.all(overrun < run.robot.control_dt + 1e-9)
    assert len(m["interval_lengths"]) >= 3 and min(m["interval_lengths"]) >= 0.1
    # the twin is the time-scaled prediction: MuJoCo stays close to it, each interval lands near its target
    assert m["max_deviation"]["position"] <= 0.05
    assert m["interval_prediction_error_max"] <= 0.02


def test_accelerations_are_differences_of_consecutive_commands_from_rest(burger_run):
    run = burger_run
    period = run.robot.control_dt
    changes = np.flatnonzero(np.any(np.diff(run.command, axis=0) != 0, axis=1)) + 1
    first = run.command[changes[0]] if changes.size else np.zeros(2)
    assert np.all(np.abs(first) <= run.metrics["peak_dv_dt"] * period + 1e-12)
    dv = np.abs(np.diff(run.command[changes, 0])) / period
    assert dv.max() <= run.metrics["peak_dv_dt"] + 1e-9


@pytest.mark.parametrize("start,goal", [((0.5, 0.0, 0.0), (0.0, 0.0, 0.0)),
                                        ((-0.6, 0.9, 2.0), (0.4, 0.2, 0.0))])
def test_other_starts_and_goals_park_within_the_limits(start, goal):
    run = run_closed_loop("diffdrive", preset="realistic", start=start, goal=goal, duration=14.0,
                          controller_options=QUICK)
    _assert_within_the_burger_limits(run)
    assert run.metrics["time_to_tolerance"] <= 1.25 * run.metrics["predicted_time"]


def test_a_given_eps_is_the_base_interval_stretched_where_the_limits_need_it():
    run = run_closed_loop("diffdrive", preset="realistic", start=(0.5, 0.3, 0.2), eps=2.0, duration=30.0)
    lengths = run.metrics["interval_lengths"]
    assert min(lengths) >= 2.0 - 1e-12
    assert lengths[0] > 2.5  # stretched: at 2 s the deadbeat interval would exceed the rim speed
    assert lengths[-1] == pytest.approx(2.0)  # near the goal the base interval is enough
    _assert_within_the_burger_limits(run)


def test_the_stepper_loop_applies_the_command_one_period_late():
    robot = make_robot("diffdrive", preset="realistic")
    spec = _spec(robot, start=(0.0, 0.0, 0.0), goal=(0.0, 0.0, 0.0), eps=None, duration=0.2, mode="sampled",
                 gamma=1.0, branch=None, record_hz=100.0, control_dt=None, tol_position=0.01, tol_heading=0.02,
                 model_params=None, stepping="period", limits="fit")

    class Constant:
        def command(self, t, pose):
            return 0.1, 0.5

    data = robot.make_data()
    robot.set_pose(data, spec.start)
    kernel = make_kernel(robot, spec.goal, 0.22, 2.84, SCALAR_MATH)
    log, periods = engine.run_stepper(robot, robot.model, data, spec, Constant(), robot.command_queue(), kernel)
    assert robot.latency_periods == 1
    assert np.all(periods.period_v == 0.1)
    t = log.record_step * spec.timing.dt
    late = t < robot.control_dt - 1e-9
    np.testing.assert_array_equal(log.record_applied[late], 0.0)  # the first period still applies rest
    np.testing.assert_allclose(log.record_applied[~late], np.tile([0.1, 0.5], ((~late).sum(), 1)))


def test_ideal_presets_keep_eq_s1_at_the_literal_eps():
    default = run_closed_loop("disk", start=(0.5, 0.5, 0.3), eps=0.5, duration=1.0)
    off = run_closed_loop("disk", start=(0.5, 0.5, 0.3), eps=0.5, duration=1.0, limits="off")
    assert default.limits == "off" and default.metrics == off.metrics
    assert default.metrics["interval_lengths"] == [0.5, 0.5]
    with pytest.raises(MjoscError, match="needs a robot with speed bounds"):
        run_closed_loop("disk", start=(0.5, 0.5, 0.3), duration=1.0, limits="fit")
    with pytest.raises(MjoscError, match="eps is required"):
        run_closed_loop("disk", start=(0.5, 0.5, 0.3), duration=1.0)
    with pytest.raises(MjoscError, match="unknown limits"):
        run_closed_loop("disk", start=(0.5, 0.5, 0.3), eps=0.5, duration=1.0, limits="soft")


def test_cli_limit_flags(capsys):
    base = ["run", "--robot", "diffdrive", "--preset", "realistic", "--start", "0.3,0.2,0.1", "--duration", "3",
            "--json"]
    assert cli_main(base + ["--eps", "1", "--limits", "clip"]) == 0
    clipped = json.loads(capsys.readouterr().out)
    assert clipped["interval_lengths"] == [1.0, 1.0, 1.0] and clipped["saturation_fraction"] > 0
    assert cli_main(base + ["--eps", "1", "--tol-position", "0.5", "--tol-heading", "1"]) == 0
    fitted = json.loads(capsys.readouterr().out)
    assert fitted["saturation_fraction"] == 0.0 and fitted["interval_lengths"][0] > 1.0
    assert fitted["time_to_tolerance"] is not None and fitted["peak_wheel_speed"] <= 0.22
    for argv, needle in ((["--eps", "1", "--fit-limits"], "--fit-limits chooses --eps"),
                         (["--limits", "clip"], "--eps is required"),
                         (["--eps", "1", "--limits", "clip", "--sensing", "odometry"], "--limits fit")):
        assert cli_main(base + argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and needle in err
    assert cli_main(["run", "--robot", "disk", "--start", "1,0,0", "--duration", "1", "--limits", "fit"]) == 2
    assert "needs a robot with speed bounds" in capsys.readouterr().err
