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


def test_interval_stepping_records_equal_a_plain_replay_of_its_commands():
    # the rollout's bookkeeping (sensor rows, state rows, qpos at each record): the same poses as
    # stepping the run's own applied commands segment by segment with mj_step
    from mjosc.physics import closed_loop, engine
    from mjosc.physics.control import ARRAY_MATH, SCALAR_MATH, make_kernel

    robot = make_robot("diffdrive")
    spec = closed_loop._spec(robot, start=STARTS[1], goal=GOALS[1], eps=0.5, duration=1.6, mode="sampled", gamma=1.0,
                             branch=None, record_hz=100.0, control_dt=None, tol_position=0.01, tol_heading=0.02,
                             model_params=None, stepping="interval")
    model, data, replay = robot.model, mujoco.MjData(robot.model), mujoco.MjData(robot.model)
    limits = closed_loop._limits(robot)
    closed_loop._place(robot, model, data, spec)
    log = engine.run_intervals(robot, model, data, spec, make_kernel(robot, spec.goal, *limits, SCALAR_MATH),
                               make_kernel(robot, spec.goal, *limits, ARRAY_MATH))
    closed_loop._place(robot, model, replay, spec)
    plan, pose, qpos = spec.plan, [], []
    for s in range(len(plan.start)):
        if plan.record[s]:
            pose.append(replay.sensordata[robot.pos_adr:robot.pos_adr + 2].copy())
            qpos.append(replay.qpos.copy())
        replay.ctrl[:] = np.asarray(robot.ctrl_matrix) @ (log.v[s], log.u1[s])  # ideal: nothing clipped
        advance(model, replay, int(plan.length[s]))
    assert not log.saturated.any() and len(pose) == len(log.record_pose) - 1
    np.testing.assert_allclose(log.record_pose[:-1, :2], pose, atol=1e-8, rtol=0)
    np.testing.assert_allclose(log.record_qpos[:-1], qpos, atol=1e-8, rtol=0)
    np.testing.assert_allclose(log.record_qpos[-1], replay.qpos, atol=1e-8, rtol=0)


@pytest.mark.parametrize("stepping", ["period", "interval"])
def test_recorded_qpos_is_the_recorded_pose(stepping):
    run = run_closed_loop("disk", start=STARTS[2], eps=0.5, duration=1.2, stepping=stepping, record_hz=80.0)
    np.testing.assert_array_equal(run.qpos[:, :2], run.pose[:, :2])  # the disk's position sensor is its origin


def test_interval_prediction_errors_of_all_intervals_at_once_equal_one_by_one():
    from mjosc.physics.twin import held_flow, interval_prediction_errors
    from mjosc.unicycle.coords import brockett_to_pose

    rng = np.random.default_rng(3)
    first = np.array([0, 5, 9, 14, 16])  # intervals of 5, 4, 5 segments and a short last one
    h = np.concatenate([np.full(5, 0.1), [0.1, 0.15, 0.15, 0.1], np.full(5, 0.1), [0.1, 0.1]])
    u1, u2, interval_x = rng.normal(size=16), rng.normal(size=16), rng.normal(size=(5, 3))
    errors = interval_prediction_errors(interval_x, first, u1, u2, h, 0.5, 0.01, completed=4)
    expected = []
    for j in range(3):  # the last interval lasts 0.2 s, not eps: no prediction error
        a, b = first[j], first[j + 1]
        end = np.array([c[-1] for c in held_flow(interval_x[j], u1[a:b], u2[a:b], h[a:b])])
        expected.append(np.hypot(*(brockett_to_pose(end) - brockett_to_pose(interval_x[j + 1]))[:2]))
    np.testing.assert_array_equal(errors, expected)
    assert interval_prediction_errors(interval_x, first, u1, u2, h, 0.5, 0.01, completed=0).size == 0


def test_an_interval_stepped_robot_mujoco_resets_keeps_nothing_of_the_reset(in_tmp_dir):
    light = {"mass_scale": 3e-5}  # a disk 3 x 10^4 times lighter: a bad acceleration, then MuJoCo's reset
    period = run_closed_loop("disk", start=(0.5, 0.5, 0.0), eps=1.0, duration=2.0, model_params=light)
    interval = run_closed_loop("disk", start=(0.5, 0.5, 0.0), eps=1.0, duration=2.0, model_params=light,
                               stepping="interval")
    assert "MuJoCo reset" in interval.failure and interval.metrics["converged"] is False
    assert interval.t[-1] < 2.0 and abs(interval.t[-1] - period.t[-1]) <= 0.02
    assert np.all(np.hypot(interval.pose[:, 0], interval.pose[:, 1]) > 0.05)  # never back at the origin


def test_bad_batch_inputs_raise_before_any_run():
    with pytest.raises(MjoscError, match="3 values"):
        run_closed_loops("disk", starts=STARTS, eps=[0.5, 1.0], duration=1.0)
    with pytest.raises(MjoscError, match="starts"):
        run_closed_loops("disk", starts=[1.0, 2.0, 3.0], eps=0.5, duration=1.0)
    with pytest.raises(MjoscError, match="friction"):
        run_closed_loops("disk", starts=STARTS, eps=0.5, duration=1.0, model_params={"friction": -1})
    with pytest.raises(MjoscError, match="batched runs are eq. S1: limits 'clip' or 'off'"):
        run_closed_loops("diffdrive", preset="realistic", starts=STARTS, eps=2.0, duration=1.0, limits="fit")
    with pytest.raises(MjoscError, match="unknown limits 'clipped'; choose one of fit, clip, off"):
        run_closed_loops("disk", starts=STARTS, eps=0.5, duration=1.0, limits="clipped")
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


def test_the_sampled_twin_is_simulate_at_the_record_times():
    from mjosc.physics.twin import make_feedback, twin_path
    from mjosc.theory.simulation import simulate
    from mjosc.unicycle.coords import brockett_to_pose

    feedback = make_feedback(0.4, 1.5, "sampled", None)
    x0 = np.array([[0.5, -1.0, 0.8], [-2.0, 0.3, -0.1]])
    t = np.arange(0, 1031) * 0.001  # intervals of 0.4 s, a last one of 0.23 s, times on the interval starts
    states, poses = twin_path(feedback, x0, t, np.zeros(3), 0.001)
    expected = simulate(feedback.system, feedback, x0, t[-1], mode="sampled", points_per_interval=2).at(t)
    np.testing.assert_allclose(states, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(poses, brockett_to_pose(expected), rtol=0, atol=1e-12)
    single, _ = twin_path(feedback, x0[1], t, np.zeros(3), 0.001)
    np.testing.assert_allclose(single, states[1], rtol=0, atol=1e-12)
