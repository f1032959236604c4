"""The envs' fast step against a plain reference: the same observations, rewards, ends and infos, bit for bit.

``ReferenceStepper`` is the step written the obvious way, with the robots' public
methods (``Robot.command``'s numpy clip and ``np.linalg.solve``, ``Robot.read_pose``,
``Robot.slip``) and fresh arrays everywhere: the arithmetic of the envs before their
hot path was tuned.  It drives a second env instance of the same configuration (its
own MuJoCo data) in lockstep with the env under test, through random, saturated and
zero actions, resets, truncations and a MuJoCo reset (divergence).
"""

from __future__ import annotations

import collections
import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import mjosc  # noqa: F401 - registers the environments
from mjosc.checks import pose as check_pose
from mjosc.envs.base import _arc
from mjosc.physics.stepping import advance, diverged, mujoco_warnings_to
from mjosc.unicycle import coords
from mjosc.unicycle.tolerance import position_heading_errors


def _goal_frame(env, x, y, th):
    gx, gy, gth = (float(g) for g in env.goal)
    xg, yg = coords.rotate_to_goal(x - gx, y - gy, math.cos(gth), math.sin(gth))
    return xg, yg, th - gth


def _brockett(xg, yg, thg):
    along, across = coords.along_across(xg, yg, thg, math.sin, math.cos)
    return thg, along, 2.0 * across - thg * along


class ReferenceStepper:
    """reset/step of a mjosc env (``env`` unwrapped) computed plainly on that env's own data."""

    def __init__(self, env):
        self.env = env
        self.mujoco = hasattr(env, "robot")
        self.diffdrive = hasattr(env, "latency_periods")

    # -- the parts of a step -------------------------------------------
    def _sensed(self):
        x, y, th = self.env.robot.read_pose(self.env.data)
        return x, y, th

    def _physics_info(self):
        env, robot = self.env, self.env.robot
        lateral, longitudinal = robot.slip(env.data)
        tx, ty, tth = self.twin
        xg, yg, thg = _goal_frame(env, tx, ty, tth)
        position, heading = position_heading_errors(xg, yg, thg)
        return {"lateral_slip": lateral, "longitudinal_slip": longitudinal, "twin_pose": np.array(self.twin),
                "twin_brockett": np.array(_brockett(xg, yg, thg)),
                "twin_pose_error": math.sqrt(position * position + heading * heading),
                "twin_deviation": math.hypot(self.pose[0] - tx, self.pose[1] - ty), "preset": env.preset}

    def _drive_info(self, extra, steps):
        env = self.env
        extra["drive_limits"] = None if env.drive_limits is None else dict(env.drive_limits)
        extra["latency_periods"] = env.latency_periods
        if env.robot.sensing is not None:
            x, y, th = env.robot.measure_pose(env.data, steps * env.dt)  # the time of the state measured
            extra["measured_pose"] = np.array([x, y, self.measured_unwrap(th)])
        return extra

    def _phase(self):
        ratio = self.steps * self.env.dt / self.env.eps
        return min(max(ratio - math.floor(ratio + 1e-9), 0.0), math.nextafter(1.0, 0.0))

    def _observe(self, pose, extra, v=0.0, w=0.0, v_cmd=0.0, w_cmd=0.0, saturated=False):
        env = self.env
        xg, yg, thg = _goal_frame(env, *(float(p) for p in pose))
        x1, x2, x3 = _brockett(xg, yg, thg)
        seen = extra.get("measured_pose", pose)
        sx, sy, sth = _goal_frame(env, *(float(p) for p in seen))
        obs = np.array([sx, sy, math.cos(sth), math.sin(sth), *_brockett(sx, sy, sth), self._phase()], np.float32)
        position, heading = position_heading_errors(xg, yg, thg)
        info = {"time": self.steps * env.dt, "dt": env.dt, "eps": env.eps, "action_scale": (env.v_max, env.w_max),
                "pose": np.array(pose, float), "pose_goal": np.array([xg, yg, thg]), "brockett": np.array([x1, x2, x3]),
                "position_error": position, "heading_error": heading,
                "pose_error": math.sqrt(position * position + heading * heading),
                "V": 0.5 * env.gamma * (x1 * x1 + x2 * x2 + x3 * x3), "v": float(v), "w": float(w),
                "v_command": float(v_cmd), "w_command": float(w_cmd), "saturated": bool(saturated),
                "in_tolerance": position <= env.tol_position and heading <= env.tol_heading}
        info.update(extra)
        return obs, info

    # -- reset and step ----------------------------------------------------
    def reset(self, seed=None, options=None):
        env = self.env
        gym.Env.reset(env, seed=seed)
        start = (options or {}).get("start")
        start = check_pose(env.draw_start() if start is None else start, "start").copy()
        start[2] = env.goal[2] + coords.wrap_angle(start[2] - env.goal[2])
        self.steps, self.held = 0, 0.0
        if not self.mujoco:
            self.pose = start
            return self._observe(start, {})
        mujoco.mj_resetData(env.model, env.data)
        with mujoco_warnings_to([]):
            env.robot.set_pose(env.data, start)
        self.unwrap = coords.HeadingUnwrapper(env.goal[2])
        x, y, th = self._sensed()
        self.pose = np.array([x, y, self.unwrap(th)])
        self.twin = tuple(float(c) for c in start)
        extra = self._physics_info()
        if self.diffdrive:
            self.pending = collections.deque([(0.0, 0.0)] * env.latency_periods)
            if env.robot.sensing is not None:
                env.robot.sensing.seed = int(env.np_random.integers(2**31))
                env.robot.reset_sensing(env.data)
                self.measured_unwrap = coords.HeadingUnwrapper(env.goal[2])
            extra = self._drive_info(extra, 0)
        return self._observe(self.pose, extra)

    def _advance(self, v, w):
        env = self.env
        if not self.mujoco:
            return np.array(_arc(*(float(p) for p in self.pose), v, w, env.dt)), {}
        if self.diffdrive:
            self.pending.append((v, w))
            v, w = self.pending.popleft()
        v_applied, w_applied, saturated = env.robot.command(env.data, v, w)
        with mujoco_warnings_to([]):
            advance(env.model, env.data, env.frame_skip)
        self.twin = _arc(*self.twin, v_applied, w_applied, env.dt)
        x, y, th = self._sensed()
        failed = bool(diverged(env.data.warning.number)) or not math.isfinite(x + y + th)
        pose = self.pose.copy() if failed else np.array([x, y, self.unwrap(th)])
        self.pose = pose
        extra = self._physics_info()
        extra.update(v_applied=v_applied, w_applied=w_applied, robot_saturated=saturated, diverged=failed)
        return pose, self._drive_info(extra, self.steps + 1) if self.diffdrive else extra

    def step(self, action):
        env = self.env
        a_v, a_w = (float(a) for a in np.asarray(action, float))
        c_v, c_w = min(max(a_v, -1.0), 1.0), min(max(a_w, -1.0), 1.0)
        pose, extra = self._advance(c_v * env.v_max, c_w * env.w_max)
        v, w = extra.pop("v_applied", c_v * env.v_max), extra.pop("w_applied", c_w * env.w_max)
        robot_saturated = extra.pop("robot_saturated", False)
        saturated = c_v != a_v or c_w != a_w or robot_saturated
        self.steps += 1
        self.pose = pose
        obs, info = self._observe(pose, extra, v, w, a_v * env.v_max, a_w * env.w_max, saturated)
        reward = -(info["V"] + env.effort_weight * (v * v + w * w)) * env.dt
        self.held = self.held + env.dt if info["in_tolerance"] else 0.0
        terminated = info["in_tolerance"] and self.held >= env.hold_time - 1e-9
        truncated = bool(info.get("diverged", False)) or (env.episode_steps is not None
                                                          and self.steps >= env.episode_steps)
        return obs, float(reward), bool(terminated and not truncated), truncated, info


def assert_same(got, want, where):
    """Equal in type and bits (arrays: dtype, shape and bytes; floats: their bits, so -0.0 != 0.0)."""
    assert type(got) is type(want), f"{where}: {type(got).__name__} != {type(want).__name__}"
    if isinstance(want, dict):
        assert list(got) == list(want), f"{where}: keys {list(got)} != {list(want)}"
        for key in want:
            assert_same(got[key], want[key], f"{where}[{key!r}]")
    elif isinstance(want, (tuple, list)):
        assert len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want)):
            assert_same(g, w, f"{where}[{i}]")
    elif isinstance(want, (np.ndarray, float)):
        got, want = np.asarray(got), np.asarray(want)
        assert got.dtype == want.dtype and got.shape == want.shape, where
        assert got.tobytes() == want.tobytes(), f"{where}: {got!r} != {want!r}"
    else:
        assert got == want, f"{where}: {got!r} != {want!r}"


def _actions(rng, steps):
    actions = rng.uniform(-1.4, 1.4, (steps, 2)).astype(np.float32)
    actions[::7] = 0.0
    actions[3::11] = (1.0, -1.0)  # exactly at the box
    actions[5::13, 1] = -0.0
    return actions


CASES = {
    "unicycle": ("mjosc/Unicycle-v0", {"goal": (0.3, -0.2, 2.0)}),
    "disk-ideal": ("mjosc/RollingDisk-v0", {"preset": "ideal"}),
    "disk-realistic": ("mjosc/RollingDisk-v0", {"preset": "realistic", "goal": (0.3, -0.2, 2.0)}),
    "diffdrive-ideal": ("mjosc/DiffDrive-v0", {"preset": "ideal"}),
    "diffdrive-realistic": ("mjosc/DiffDrive-v0", {"preset": "realistic", "tol_position": 0.3, "tol_heading": 3.0}),
    "diffdrive-sensing": ("mjosc/DiffDrive-v0", {"preset": "realistic", "sensing": {"kind": "odometry"},
                                                  "goal": (-0.5, 0.4, -1.0)}),
    "diffdrive-noise": ("mjosc/DiffDrive-v0", {"preset": "ideal", "sensing": {"noise_position": 0.01,
                                                                               "noise_heading": 0.02}}),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_step_matches_the_plain_reference_bit_for_bit(case):
    env_id, kwargs = CASES[case]
    fast = gym.make(env_id, episode_steps=90, **kwargs).unwrapped
    reference = ReferenceStepper(gym.make(env_id, episode_steps=90, **kwargs).unwrapped)
    rng = np.random.default_rng(7)
    seeds = iter(range(100, 200))
    starts = iter([None, (0.05, 0.0, 0.02), (1e-3, -2e-3, 2 * math.pi), None])
    for episode in range(4):
        seed, options = next(seeds), {"start": next(starts)}
        assert_same(fast.reset(seed=seed, options=options), reference.reset(seed=seed, options=options),
                    f"{case} reset {episode}")
        for k, action in enumerate(_actions(rng, 90)):
            got, want = fast.step(action), reference.step(action)
            assert_same(got, want, f"{case} episode {episode} step {k}")
            if want[2] or want[3]:
                break


@pytest.mark.parametrize("env_id", ["mjosc/RollingDisk-v0", "mjosc/DiffDrive-v0"])
def test_a_diverged_step_matches_the_reference(env_id, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    envs = [gym.make(env_id).unwrapped for _ in range(2)]
    for env in envs:  # explicit Euler with an absurdly stiff servo: MuJoCo resets after a bad qacc
        env.model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
        env.model.actuator_gainprm[:, 0] = 1e4
        env.model.actuator_biasprm[:, 2] = -1e4
    fast, reference = envs[0], ReferenceStepper(envs[1])
    options = {"start": (1.0, 1.0, 0.5)}
    assert_same(fast.reset(seed=1, options=options), reference.reset(seed=1, options=options), "reset")
    for k in range(300):
        got, want = fast.step(np.array([0.6, -0.8], np.float32)), reference.step(np.array([0.6, -0.8], np.float32))
        assert_same(got, want, f"step {k}")
        if want[3]:
            break
    assert want[3] and want[4]["diverged"]


@pytest.mark.parametrize("env_id", ["mjosc/RollingDisk-v0", "mjosc/DiffDrive-v0"])
@pytest.mark.parametrize("preset", ["ideal", "realistic"])
def test_the_float_command_writes_robot_commands_ctrl(env_id, preset):
    """RobotEnv._command (the disk's diagonal map on floats, the rim-speed clip on floats) against
    Robot.command (numpy's clip, BLAS's product, np.linalg.solve): the same ctrl bits and applied (v, w)."""
    env = gym.make(env_id, preset=preset).unwrapped
    data = env.robot.make_data()
    rng = np.random.default_rng(5)
    commands = rng.uniform(-3.0, 3.0, (3000, 2)) * (env.v_max, env.w_max)
    commands[::4] = 0.0
    commands[1::5, 0] = -0.0
    commands[2::6, 1] = -0.0
    commands[3::7] = (-0.0, -0.0)
    for v, w in commands.tolist():
        got = env._command(v, w)
        want = env.robot.command(data, v, w)
        assert_same(got, want, f"command ({v!r}, {w!r})")
        assert env.data.ctrl.tobytes() == data.ctrl.tobytes(), (v, w, env.data.ctrl, data.ctrl)
