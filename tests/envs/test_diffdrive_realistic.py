"""mjosc/DiffDrive-v0 realistic: the Burger's command period, latency, episode length, sensing and the laws on it."""

import math

import gymnasium
import numpy as np
import pytest

import mjosc  # noqa: F401 - registers the ids
from mjosc.controllers import make_controller
from mjosc.errors import MjoscError
from mjosc.benchmark.episode import start_seeds
from mjosc.unicycle.tolerance import tolerance_outcome

#: the third start of `mjosc compare --seed 0` (goal frame (0.87, -0.49, -0.32))
START = start_seeds(0, 3)[2]


def make(**kwargs):
    return gymnasium.make("mjosc/DiffDrive-v0", preset="realistic", **kwargs).unwrapped


def test_realistic_timing_and_episode_length_follow_the_preset_and_ideal_keeps_its_own():
    env = make()
    assert env.frame_skip == 17 and env.dt == pytest.approx(0.034)
    assert env.episode_steps == 1177 and env.episode_steps * env.dt == pytest.approx(40.0, abs=0.02)
    assert env.latency_periods == 1
    ideal = gymnasium.make("mjosc/DiffDrive-v0").unwrapped
    assert ideal.frame_skip == 40 and ideal.dt == pytest.approx(0.02) and ideal.episode_steps == 1000
    assert ideal.latency_periods == 0


def test_the_env_ends_its_own_episodes_after_episode_steps():
    env = make(episode_steps=3)
    env.reset(seed=0)
    ends = [env.step([0.0, 0.0])[3] for _ in range(3)]
    assert ends == [False, False, True]


def test_a_command_reaches_the_wheels_latency_periods_steps_later():
    env = make(latency_periods=2)
    _, info = env.reset(seed=0)
    assert info["drive_limits"] == {"wheel_speed_max": 0.22, "track": pytest.approx(0.16),
                                    "linear_acceleration_max": 2.5, "angular_acceleration_max": 3.2,
                                    "v_max": 0.22, "w_max": 2.84}
    applied = [env.step([0.5, 0.0])[4]["v"] for _ in range(3)]
    assert applied[:2] == [0.0, 0.0] and applied[2] == pytest.approx(0.5 * 0.22)


def test_odometry_integrates_the_gyro_over_each_step_it_measures():
    # exact odometry (no bias, no noise): each step's heading is the trapezoid of the yaw rates at its two ends
    # over dt (measured at the time after the step, not one step late over dt = 0)
    env = gymnasium.make("mjosc/DiffDrive-v0", chassis="planar",
                         sensing={"kind": "odometry", "gyro_bias": 0.0, "gyro_noise": 0.0}).unwrapped
    env.reset(seed=0, options={"start": (0.0, 0.0, 0.0)})
    rate, heading = env.robot.read_yaw_rate(env.data), 0.0
    for _ in range(4):
        info = env.step([0.0, 0.5])[4]
        now = env.robot.read_yaw_rate(env.data)
        heading += 0.5 * (rate + now) * env.dt
        rate = now
        assert info["measured_pose"][2] == pytest.approx(heading, abs=1e-12)
    assert info["pose"][2] - info["measured_pose"][2] < 0.03  # the first step's trapezoid from rest


def test_pose_noise_enters_the_observation_while_info_keeps_the_true_pose():
    env = make(sensing={"noise_position": 0.01, "noise_heading": 0.01})
    obs, info = env.reset(seed=4)
    offsets = []
    for _ in range(200):
        obs, _, _, _, info = env.step([0.0, 0.0])
        offsets.append(obs[:2] - info["pose_goal"][:2])
    spread = np.std(np.array(offsets), axis=0)
    assert np.all((spread > 0.007) & (spread < 0.013))  # sigma 1 cm on each axis
    plain_obs, plain_info = make().reset(seed=4)
    assert np.allclose(plain_obs[:2], plain_info["pose_goal"][:2], atol=1e-6)
    with pytest.raises(MjoscError, match="sensing"):
        make(sensing=0.01)


def _episode(name, seed, steps):
    env = make(episode_steps=steps)
    controller = make_controller(name)
    obs, info = env.reset(seed=seed)
    controller.reset(obs, info)
    t, pos, head, sat, rim = [0.0], [info["position_error"]], [info["heading_error"]], [], []
    truncated = False
    while not truncated:
        obs, _, _, truncated, info = env.step(controller.act(obs, info))
        t.append(info["time"])
        pos.append(info["position_error"])
        head.append(info["heading_error"])
        sat.append(info["saturated"])
        rim.append(abs(info["v_command"]) + 0.08 * abs(info["w_command"]))  # before the robot clips
    outcome = tolerance_outcome(t, pos, head, tol_position=env.tol_position, tol_heading=env.tol_heading,
                                hold_time=env.hold_time)
    return outcome, np.mean(sat), max(rim)


def test_the_limit_aware_oscillating_law_parks_within_the_rim_limit():
    outcome, saturation, rim = _episode("oscillating", START, 450)  # 15.3 s
    assert outcome.success and outcome.time_to_tolerance < 9.0  # measured 6.8 s
    assert rim <= 0.22 + 1e-9 and saturation < 0.02


def test_the_oscillating_law_plans_again_when_its_plan_ends_far_from_the_goal():
    # a robot held still 0.58 m from the goal, with the realistic preset's command latency: once the plan (5.2 s)
    # and the interval steering to the goal after it (30.5 s, within the limits) have run out, it plans anew
    env = make()
    obs, info = env.reset(seed=0, options={"start": (0.5, -0.3, 0.4)})
    controller = make_controller("oscillating")
    controller.reset(obs, info)
    plans = []
    for step in range(int(37.0 / env.dt)):
        controller.act(obs, {**info, "time": step * env.dt})
        plan = controller._parking.controller.plan
        if not plans or plan is not plans[-1]:
            plans.append(plan)
    assert len(plans) == 2


def test_polar_with_the_limit_gains_parks_and_keeps_its_arc_within_the_rim_limit():
    outcome, saturation, rim = _episode("polar", START, 600)  # 20.4 s
    assert outcome.success and rim <= 0.22 + 1e-9 and saturation < 0.05
    assert make_controller("polar", k_rho=1.0).k_rho == 1.0  # given gains are never replaced


def test_the_ppo_controller_picks_the_policy_of_the_env():
    pytest.importorskip("stable_baselines3")
    from mjosc.controllers.ppo import DEFAULT_POLICY, DIFFDRIVE_POLICY

    if not DIFFDRIVE_POLICY.is_file():
        pytest.skip("no shipped DiffDrive policy")
    controller = make_controller("ppo")
    env = make()
    obs, info = env.reset(seed=0)
    controller.reset(obs, info)
    assert controller.path == DIFFDRIVE_POLICY
    obs, info = gymnasium.make("mjosc/Unicycle-v0").reset(seed=0)
    controller.reset(obs, info)
    assert controller.path == DEFAULT_POLICY
    assert math.isfinite(float(controller.act(obs, info)[0]))


def test_the_ppo_controller_loads_only_the_policy_it_uses(monkeypatch):
    # without a policy given, nothing is loaded until reset picks the env's: one load, on DiffDrive its policy
    from mjosc.controllers import ppo

    loads = []
    monkeypatch.setattr(ppo, "require_rl", lambda: None)
    monkeypatch.setattr(ppo, "_load", lambda path: loads.append(path) or object())
    controller = make_controller("ppo")
    assert loads == []
    obs, info = make().reset(seed=0)
    controller.reset(obs, info)
    controller.model
    controller.reset(obs, info)
    controller.model
    assert loads == [ppo.DIFFDRIVE_POLICY]
