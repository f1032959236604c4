"""The batched closed-loop engine, the shared stepping and divergence check, interval stepping."""

import gymnasium
import mujoco
import numpy as np
import pytest

from mjosc.errors import MjoscError
from mjosc.physics import run_closed_loop, run_closed_loops
from mjosc.physics.robots import make_robot
from mjosc.physics.stepping import advance, diverged
from mjosc.physics.timing import plan_timing, segment_plan

STARTS = [(1.0, 1.0, 0.5), (-0.5, 0.8, 2.0), (0.3, -0.6, -1.0)]
GOALS = [(0.0, 0.0, 0.0), (0.2, 0.1, 0.3), (0.0, 0.0, 0.0)]
EPS = [0.5, 1.0, 0.5]
GAMMA = [1.0, 1.0, 0.5]
PARAMS = [None, {"friction": 5.0}, {"mass_scale": 1.5}]


def _flat(metrics, prefix=""):
    out = {}
    for key, value in metrics.items():
        if isinstance(value, dict) and key != "warnings":
            out.update(_flat(value, prefix + key + "."))
        else:
            out[prefix + key] = value
    return out


def test_a_batch_of_three_equals_three_single_runs_row_for_row():
    kw = dict(duration=2.2)
    batch = run_closed_loops("disk", starts=STARTS, goals=GOALS, eps=EPS, gamma=GAMMA, model_params=PARAMS, **kw)
    for i, record in enumerate(batch):
        single = run_closed_loop("disk", start=STARTS[i], goal=GOALS[i], eps=EPS[i], gamma=GAMMA[i],
                                 model_params=PARAMS[i], **kw)
        got, want = _flat(record.metrics), _flat(single.metrics)
        assert list(got) == list(want)
        for key in want:
            if isinstance(want[key], float):
                assert got[key] == pytest.approx(want[key], abs=1e-9, rel=0), (i, key)
            else:
                assert got[key] == want[key], (i, key)
        assert record.t.shape == single.t.shape
        np.testing.assert_allclose(record.pose, single.pose, atol=1e-9, rtol=0)
        np.testing.assert_allclose(record.twin_pose, single.twin_pose, atol=1e-9, rtol=0)
    # the parameters did something: friction 5 and a heavier disk move differently from the default
    assert batch[1].metrics["lateral_slip_rms"] != batch[0].metrics["lateral_slip_rms"]


@pytest.mark.parametrize("batched", [False, True])
def test_model_friction_reaches_the_disks_tyre_floor_pair(batched):
    """model_params friction (mjosc sweep --friction) is the robot's own friction option, bit for bit: the
    disk's contact is an explicit pair, whose friction MuJoCo takes instead of the geoms'."""
    def run(**options):
        if batched and "model_params" in options:
            return run_closed_loops("disk", preset="realistic", starts=[(1.0, 1.0, 0.5)], eps=0.5, duration=1.0,
                                    limits="clip", **options)[0]
        return run_closed_loop("disk", preset="realistic", start=(1.0, 1.0, 0.5), eps=0.5, duration=1.0,
                               limits="clip", **options)

    slips = []
    for mu in (0.2, 1.0):
        through_model, through_robot = run(model_params={"friction": mu}), run(robot_options={"friction": mu})
        np.testing.assert_array_equal(through_model.pose, through_robot.pose)
        slips.append(through_model.metrics["lateral_slip_rms"])
    assert slips[0] > 1.2 * slips[1]  # low friction slides more


def test_a_robot_mujoco_resets_fails_alone_in_the_batch(in_tmp_dir):
    # a disk 10^4 times lighter under the same servos: MuJoCo finds a bad acceleration and resets it
    params = [None, {"mass_scale": 1e-4}]
    runs = run_closed_loops("disk", starts=[(1.0, 1.0, 0.5), (0.5, 0.5, 0.0)], eps=1.0, duration=2.0,
                            model_params=params)
    assert runs[0].failure is None and runs[0].t[-1] == pytest.approx(2.0) and runs[0].metrics["converged"] is not None
    light = runs[1]
    assert "MuJoCo reset" in light.failure and light.metrics["converged"] is False
    assert light.metrics["warnings"].get("mjWARN_BADQACC", 0) >= 1 and light.t[-1] < 2.0
    assert light.warning_messages
    single = run_closed_loop("disk", start=(0.5, 0.5, 0.0), eps=1.0, duration=2.0, model_params=params[1])
    assert single.failure == light.failure and single.t[-1] == light.t[-1]
    np.testing.assert_allclose(light.pose, single.pose, atol=1e-9)
    # nothing of the reset simulation (back at the origin) is in the record
    assert np.all(np.hypot(light.pose[:, 0], light.pose[:, 1]) > 0.05)
    assert list(in_tmp_dir.iterdir()) == []  # no MUJOCO_LOG.TXT


def test_the_divergence_check_reads_the_reset_warnings(in_tmp_dir):
    robot = make_robot("disk")
    data = robot.make_data()
    robot.set_pose(data, (0.0, 0.0, 0.0))
    assert not diverged(data.warning.number)
    data.qpos[0] = 1e30
    mujoco.set_mju_user_warning(lambda text: None)
    try:
        advance(robot.model, data, 2)
    finally:
        mujoco.set_mju_user_warning(None)
    assert diverged(data.warning.number)
    counters = np.zeros((3, int(mujoco.mjtWarning.mjNWARNING)), int)
    counters[1, int(mujoco.mjtWarning.mjWARN_BADQVEL)] = 1
    assert diverged(counters).tolist() == [False, True, False]


def test_the_stepping_sequence_is_plain_steps_with_current_sensors():
    robot = make_robot("disk")
    a, b = robot.make_data(), robot.make_data()
    for data in (a, b):
        robot.set_pose(data, (0.3, 0.2, 0.4), v=0.5, w=0.3)
    advance(robot.model, a, 5)
    mujoco.mj_step(robot.model, b, 5)
    np.testing.assert_array_equal(a.qpos, b.qpos)  # bitwise the same physics
    assert not np.array_equal(a.sensordata, b.sensordata)  # b's sensors lag one step
    mujoco.mj_forward(robot.model, b)
    np.testing.assert_allclose(a.sensordata, b.sensordata, atol=1e-12)


def test_the_segment_plan_cuts_at_periods_intervals_and_records():
    timing = plan_timing(5e-4, eps=0.0105, duration=0.03, control_dt=2e-3, record_hz=100.0)
    plan = segment_plan(timing)
    assert timing.interval_steps == 21 and timing.total_steps == 60
    assert plan.start[0] == 0 and plan.start[-1] + plan.length[-1] == 60
    assert np.all(plan.start[1:] == plan.start[:-1] + plan.length[:-1])
    for j in range(timing.n_intervals):  # periods restart at every interval start
        assert j * 21 in plan.start.tolist()
    assert set(range(0, 60, 20)) <= set(plan.start.tolist())
    assert plan.record.sum() == 3 and np.all(plan.length <= 4)


def test_interval_stepping_matches_period_stepping_closely():
    period = run_closed_loop("disk", start=STARTS[0], eps=0.5, duration=6.0)
    interval = run_closed_loop("disk", start=STARTS[0], eps=0.5, duration=6.0, stepping="interval")
    assert interval.stepping == "interval" and interval.t.shape == period.t.shape
    assert interval.metrics["interval_prediction_error_max"] <= 0.01
    assert np.max(np.hypot(*(interval.pose - period.pose)[:, :2].T)) < 0.02
    assert interval.metrics["final_brockett_norm"] < 0.1 * np.linalg.norm(interval.brockett[0])
    with pytest.raises(MjoscError, match="sampled"):
        run_closed_loop("disk", start=STARTS[0], eps=0.5, duration=1.0, mode="classical", stepping="interval")


def test_bad_batch_inputs_raise_before_any_run():
    with pytest.raises(MjoscError, match="3 values"):
        run_closed_loops("disk", starts=STARTS, eps=[0.5, 1.0], duration=1.0)
    with pytest.raises(MjoscError, match="starts"):
        run_closed_loops("disk", starts=[1.0, 2.0, 3.0], eps=0.5, duration=1.0)
    with pytest.raises(MjoscError, match="friction"):
        run_closed_loops("disk", starts=STARTS, eps=0.5, duration=1.0, model_params={"friction": -1})
    with pytest.raises(MjoscError, match="model parameter"):
        run_closed_loop("disk", start=STARTS[0], eps=0.5, duration=1.0, model_params={"damping": 1})
    with pytest.raises(MjoscError, match="too far out"):
        run_closed_loop("disk", start=(1e30, 0.0, 0.0), eps=0.5, duration=1.0)


def test_the_env_reports_mujoco_resets_and_refuses_unrepresentable_starts(in_tmp_dir):
    with pytest.raises(MjoscError, match="too far out"):
        gymnasium.make("mjosc/RollingDisk-v0").reset(seed=0, options={"start": [1e30, 0.0, 0.0]})
    env = gymnasium.make("mjosc/RollingDisk-v0")
    env.reset(seed=0, options={"start": [0.5, 0.5, 0.0]})
    env.unwrapped.data.qpos[0] = 1e30  # a state MuJoCo cannot step: it resets and warns
    *_, truncated, info = env.step(np.zeros(2))
    assert info["diverged"] and truncated
    assert env.unwrapped.warning_messages
    env.close()
    assert list(in_tmp_dir.iterdir()) == []  # no MUJOCO_LOG.TXT


def test_cli_run_takes_the_stepping_option(capsys):
    from mjosc.cli import main as cli_main
    argv = ["run", "--robot", "disk", "--start", "0.5,0.5,0.3", "--eps", "0.5", "--duration", "1",
            "--stepping", "interval"]
    assert cli_main(argv) == 0
    assert "interval stepping" in capsys.readouterr().out


@pytest.mark.parametrize("eps, needle", [(1e-300, "shorter than one physics step"), (1e308, "physics steps")])
def test_the_api_bounds_eps_before_any_step(eps, needle):
    from mjosc.errors import MjoscError
    from mjosc.physics.closed_loop import run_closed_loop

    with pytest.raises(MjoscError, match=needle):
        run_closed_loop("disk", start=(1.0, 1.0, 0.5), eps=eps, duration=1.0)
