"""Batched vector envs: N MuJoCo robots of ``mjosc/RollingDisk-v0`` or ``mjosc/DiffDrive-v0`` in one ``mujoco.batch.Batch``.

    envs = gymnasium.make_vec("mjosc/RollingDisk-v0", num_envs=32, vectorization_mode="vector_entry_point")

Each step writes all N actuator commands, steps the batch (``frame_skip``
physics steps per simulation, on the batch's C threads) and computes the N
observations, rewards and infos with numpy at once.  What every sub-env sees is
what ``gymnasium.make_vec(..., vectorization_mode="sync")`` gives for the same
seeds (tests/envs/test_vector.py: equal to 1e-9 over steps and autoresets): the
same :class:`~mjosc.envs.robot.RobotEnv` arguments, the ``max_episode_steps``
time limit of ``gymnasium.make``, Gymnasium's info layout (``info[key]`` with a
mask ``info["_" + key]``) and its autoreset modes (``autoreset_mode``,
default ``NEXT_STEP``: the step after an episode ends resets that sub-env, with
reward 0 and its action ignored; ``DISABLED``: reset with
``options={"reset_mask": mask}``).  Rendering is not offered (use single envs).

| argument | default | meaning |
|---|---|---|
| num_envs | | robots in the batch |
| max_episode_steps | None | truncate after this many steps (``make_vec`` passes the id's, 1000) |
| autoreset_mode | NEXT_STEP | ``AutoresetMode.NEXT_STEP`` or ``DISABLED`` |
| nthread | 0 | batch threads (0: all CPUs) |
| other keywords | | as the single env (preset, frame_skip, goal, eps, ...) |
"""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from mjosc.envs.diffdrive import DiffDriveEnv
from mjosc.envs.rolling_disk import RollingDiskEnv
from mjosc.errors import MjoscError
from mjosc.checks import pose as _pose
from mjosc.physics.stepping import advance_batch, check_representable, diverged, mujoco_warnings_to
from mjosc.unicycle import coords
from mjosc.unicycle.tolerance import pose_errors

__all__ = ["RobotVectorEnv", "RollingDiskVectorEnv", "DiffDriveVectorEnv"]

_NEXT_TO_ONE = math.nextafter(1.0, 0.0)
_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED)


def arc_steps(pose: np.ndarray, v: np.ndarray, w: np.ndarray, dt: float) -> np.ndarray:
    """:func:`mjosc.envs.base.arc_step` for N poses (N, 3) at once (the same chord formula)."""
    phi = 0.5 * w * dt
    safe = np.where(phi != 0.0, phi, 1.0)
    chord = v * dt * np.where(phi != 0.0, np.sin(safe) / safe, 1.0)
    mid = pose[:, 2] + phi
    return np.stack([pose[:, 0] + chord * np.cos(mid), pose[:, 1] + chord * np.sin(mid), pose[:, 2] + w * dt], axis=1)


class RobotVectorEnv(gym.vector.VectorEnv):
    """N sub-envs of ``env_class`` stepped in one ``mujoco.batch.Batch`` (see the module docstring)."""

    env_class = RollingDiskEnv

    def __init__(self, num_envs: int, *, max_episode_steps: int | None = None,
                 autoreset_mode=AutoresetMode.NEXT_STEP, nthread: int = 0, **env_kwargs):
        from mujoco.batch import Batch

        if int(num_envs) != num_envs or num_envs < 1:
            raise MjoscError(f"num_envs must be a positive integer, got {num_envs!r}")
        if max_episode_steps is not None and (int(max_episode_steps) != max_episode_steps or max_episode_steps < 1):
            raise MjoscError(f"max_episode_steps must be a positive integer or None, got {max_episode_steps!r}")
        mode = AutoresetMode(autoreset_mode)
        if mode not in _MODES:
            raise MjoscError(f"autoreset_mode {mode.value!r} is not supported; use NextStep or Disabled")
        if env_kwargs.get("render_mode") is not None:
            raise MjoscError("the batched vector env does not render; use vectorization_mode='sync' to render")
        # one checked single env holds the arguments, spaces, robot and start distribution
        self.template = self.env_class(**env_kwargs)
        if getattr(self.template, "latency_periods", 0) or getattr(self.template.robot, "sensing", None) is not None:
            raise MjoscError("the batched vector env applies each command at once and senses ground truth; "
                             "pass latency_periods=0 and no sensing, or use vectorization_mode='sync'")
        self.num_envs = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.autoreset_mode = mode
        self.metadata = {**self.template.metadata, "autoreset_mode": mode}
        self.single_observation_space = self.template.observation_space
        self.single_action_space = self.template.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.robot, self.model = self.template.robot, self.template.model
        self.batch = Batch(self.model, self.num_envs, nthread=int(nthread))
        self._sensors, self._ctrl = self.batch.bind("sensordata"), self.batch.bind("ctrl")
        self._scratch = mujoco.MjData(self.model)
        self._state_row = np.empty(self.batch.nstate)
        self.warning_messages: list[str] = []
        self._rngs: list = [None] * self.num_envs
        n = self.num_envs
        self._pose, self._twin, self._heading = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)
        self._steps, self._elapsed, self._held = np.zeros(n, int), np.zeros(n, int), np.zeros(n)
        self._autoreset = np.zeros(n, bool)
        self._all = np.ones(n, bool)
        self._all.flags.writeable = False  # shared by the steps' masks below (copied into each info)
        self._action_scale = np.empty(n, object)
        self._action_scale[:] = [(self.template.v_max, self.template.w_max)] * n
        self._preset = np.full(n, self.template.preset, dtype=object)

    # -- resets ---------------------------------------------------------
    def _seed(self, ids, seed) -> None:
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise MjoscError(f"seed must be None, an int or {self.num_envs} seeds, got {len(seeds)}")
        for i in ids:
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])

    def _starts(self, ids, options: dict) -> np.ndarray:
        """World starts of the sub-envs ``ids``: drawn by each one's generator, or ``options['start']``."""
        given = options.get("start")
        goal = self.template.goal
        starts = []
        for row, i in enumerate(ids):
            if given is None:
                self.template.np_random = self._rngs[i]  # the single env's draw, with sub-env i's generator
                start = self.template.draw_start()
            else:
                given_array = np.asarray(given, float)
                start = _pose(given_array if given_array.ndim == 1 else given_array[i], "options['start']").copy()
            start[2] = goal[2] + coords.wrap_angle(start[2] - goal[2])
            check_representable(start, "options['start']")
            starts.append(start)
        return np.array(starts).reshape(-1, 3)

    def _place(self, ids, starts) -> None:
        """Put sub-envs ``ids`` at rest at ``starts`` (as RobotEnv._place): state rows, warnings, sensors."""
        scratch, state = self._scratch, self._state_row
        with mujoco_warnings_to(self.warning_messages):
            for i, start in zip(ids, starts):
                mujoco.mj_resetData(self.model, scratch)
                self.robot.set_pose(scratch, start)
                mujoco.mj_getState(self.model, scratch, state, mujoco.mjtState.mjSTATE_INTEGRATION)
                self.batch.state[i] = state
                self.batch.warning[i, :, 0] = scratch.warning.lastinfo
                self.batch.warning[i, :, 1] = scratch.warning.number
            self.batch.forward(ids=np.asarray(ids))  # sensors of the new state, as set_pose's mj_forward
        self._twin[ids] = starts
        self._steps[ids] = 0
        self._elapsed[ids] = 0
        self._held[ids] = 0.0
        self._autoreset[ids] = False

    def reset(self, *, seed=None, options: dict | None = None):
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(self.num_envs, bool)
        mask = np.asarray(mask)
        if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
            raise MjoscError(f"options['reset_mask'] must be a ({self.num_envs},) bool array with a True entry")
        ids = np.flatnonzero(mask)
        self._seed(ids, seed)
        self._place(ids, self._starts(ids, options))
        zeros = np.zeros(self.num_envs)
        pose = self._sense(mask, ~mask)
        obs, info = self._observe(pose, zeros, zeros, zeros, zeros, np.zeros(self.num_envs, bool), None)
        return obs, self._masked(info, mask)

    # -- stepping -------------------------------------------------------
    def _sense(self, reset, keep) -> np.ndarray:
        """Poses (N, 3), heading continuous, from the sensors; rows ``keep`` keep their last pose
        (a failed simulation, or a sub-env not part of a partial reset)."""
        s, p, q = self._sensors, self.robot.pos_adr, self.robot.quat_adr
        raw = coords.yaw_from_quaternion(s[:, q], s[:, q + 1], s[:, q + 2], s[:, q + 3])
        previous = np.where(reset, self.template.goal[2], self._heading)
        heading = np.where(keep, self._heading, coords.continue_heading(previous, raw))
        self._heading = heading
        pose = np.where(keep[:, None], self._pose, np.stack([s[:, p], s[:, p + 1], heading], axis=1))
        self._pose = pose
        return pose

    def step(self, actions):
        actions = np.asarray(actions, dtype=float)
        if actions.shape != (self.num_envs, 2) or not np.all(np.isfinite(actions)):
            raise MjoscError(f"actions must be ({self.num_envs}, 2) finite numbers scaled to [-1, 1], "
                             f"got shape {actions.shape}")
        resetting = self._autoreset.copy() if self.autoreset_mode is AutoresetMode.NEXT_STEP else \
            np.zeros(self.num_envs, bool)
        if self.autoreset_mode is AutoresetMode.DISABLED and self._autoreset.any():
            raise MjoscError("a sub-env's episode ended: reset it with options={'reset_mask': mask} first")
        stepping = ~resetting
        scale = np.array([self.template.v_max, self.template.w_max])
        clipped = np.clip(actions, -1.0, 1.0)
        commanded, wanted = actions * scale, clipped * scale
        v, w, robot_saturated = self.robot.clip_command(wanted[:, 0], wanted[:, 1])
        saturated = np.any(clipped != actions, axis=1) | robot_saturated
        every = not resetting.any()  # the common step: no sub-env resets, no masks to apply
        dt = self.template.dt
        with mujoco_warnings_to(self.warning_messages):
            if every:
                self._ctrl[:] = self._ctrl_for(v, w)
                advance_batch(self.batch, self.template.frame_skip)
                self._twin = arc_steps(self._twin, v, w, dt)
            else:
                self._ctrl[stepping] = self._ctrl_for(v, w)[stepping]
                self.batch.step(ids=np.flatnonzero(stepping), nstep=self.template.frame_skip,
                                stage=mujoco.mjtStage.mjSTAGE_VEL)
                self._twin[stepping] = arc_steps(self._twin[stepping], v[stepping], w[stepping], dt)
        self._steps[stepping] += 1
        self._elapsed[stepping] += 1
        if not every:
            ids = np.flatnonzero(resetting)
            self._seed(ids, None)
            self._place(ids, self._starts(ids, {}))
        failed = stepping & self._failed()
        pose = self._sense(resetting, failed)
        if every:
            obs, info = self._observe(pose, v, w, commanded[:, 0], commanded[:, 1], saturated, failed)
        else:
            keep = stepping.astype(float)
            obs, info = self._observe(pose, v * keep, w * keep, commanded[:, 0] * keep, commanded[:, 1] * keep,
                                      saturated & stepping, failed)
        reward = np.where(stepping, -(info["V"] + self.template.effort_weight * (v * v + w * w)) * dt, 0.0)
        terminated, truncated = self._episode_ends(info, stepping, failed)
        self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, self._masked(info, self._all, stepping)

    def _ctrl_for(self, v, w) -> np.ndarray:
        """Robot.ctrl_for row by row: (1, 2) @ (2, nu) products are bitwise the single env's commands
        (one (N, 2) @ (2, nu) product rounds differently, and contact dynamics amplify it)."""
        return np.matmul(np.stack([v, w], axis=1)[:, None, :], self.robot.ctrl_matrix.T)[:, 0, :]

    def _failed(self) -> np.ndarray:
        """MuJoCo reset the simulation, or its pose is no longer finite."""
        s, p, q = self._sensors, self.robot.pos_adr, self.robot.quat_adr
        raw = coords.yaw_from_quaternion(s[:, q], s[:, q + 1], s[:, q + 2], s[:, q + 3])
        return diverged(self.batch.warning[:, :, 1]) | ~np.isfinite(s[:, p] + s[:, p + 1] + raw)

    def _episode_ends(self, info, stepping, failed):
        dt, hold = self.template.dt, self.template.hold_time
        inside = info["in_tolerance"]
        self._held = np.where(stepping, np.where(inside, self._held + dt, 0.0), self._held)
        terminated = stepping & inside & (self._held >= hold - 1e-9) & ~failed
        truncated = failed.copy()
        if self.max_episode_steps is not None:
            truncated |= stepping & (self._elapsed >= self.max_episode_steps)  # gymnasium's TimeLimit
        return terminated, truncated

    # -- observations and infos ----------------------------------------
    def _phase(self) -> np.ndarray:
        ratio = self._steps * self.template.dt / self.template.eps
        return np.clip(ratio - np.floor(ratio + 1e-9), 0.0, _NEXT_TO_ONE)

    def _observe(self, pose, v, w, v_cmd, w_cmd, saturated, failed):
        """Observations (N, 8) float32 and the info arrays of every sub-env (RobotEnv's keys)."""
        env = self.template
        goal = env._goal
        xg, yg, thg = coords.goal_frame_components(pose[:, 0], pose[:, 1], pose[:, 2], *goal)
        x1, x2, x3 = coords.brockett_components(xg, yg, thg)
        position, heading = pose_errors(np.stack([xg, yg, thg], axis=1))
        phase = self._phase()
        obs = np.stack([xg, yg, np.cos(thg), np.sin(thg), x1, x2, x3, phase], axis=1).astype(np.float32)
        info = {
            "time": self._steps * env.dt, "dt": np.full(self.num_envs, env.dt), "eps": np.full(self.num_envs, env.eps),
            "action_scale": self._action_scale.copy(), "pose": pose.copy(), "pose_goal": np.stack([xg, yg, thg], axis=1),
            "brockett": np.stack([x1, x2, x3], axis=1), "position_error": position, "heading_error": heading,
            "pose_error": np.sqrt(position * position + heading * heading),
            "V": 0.5 * env.gamma * (x1 * x1 + x2 * x2 + x3 * x3), "v": v, "w": w, "v_command": v_cmd,
            "w_command": w_cmd, "saturated": saturated,
            "in_tolerance": (position <= env.tol_position) & (heading <= env.tol_heading),
        }
        info.update(self._physics_info(pose))
        if hasattr(env, "drive_limits"):  # DiffDrive-v0's limits and latency, the same for every sub-env
            limits, n = env.drive_limits, self.num_envs
            # a dict value is laid out as Gymnasium's sync env does: one array and one mask per key
            info["drive_limits"] = np.array([None] * n, dtype=object) if limits is None else {
                **{key: np.full(n, value) for key, value in limits.items()},
                **{f"_{key}": np.ones(n, bool) for key in limits}}
            info["latency_periods"] = np.full(self.num_envs, env.latency_periods)
        if failed is not None:
            info["diverged"] = failed
        return obs, info

    def _physics_info(self, pose) -> dict:
        lateral, longitudinal = self.robot.slip_arrays(self._sensors)
        if np.ndim(longitudinal) > 1:  # per wheel: the largest (signed), as Robot.slip
            longitudinal = longitudinal[np.arange(len(longitudinal)), np.argmax(np.abs(longitudinal), axis=1)]
        twin = self._twin
        goal = self.template._goal
        tx, ty, tth = coords.goal_frame_components(twin[:, 0], twin[:, 1], twin[:, 2], *goal)
        position, heading = pose_errors(np.stack([tx, ty, tth], axis=1))
        return {
            "lateral_slip": np.array(lateral, float), "longitudinal_slip": np.array(longitudinal, float),
            "twin_pose": twin.copy(), "twin_brockett": np.stack(coords.brockett_components(tx, ty, tth), axis=1),
            "twin_pose_error": np.sqrt(position * position + heading * heading),
            "twin_deviation": np.hypot(pose[:, 0] - twin[:, 0], pose[:, 1] - twin[:, 1]),
            "preset": self._preset.copy(),
        }

    @staticmethod
    def _masked(info: dict, rows, diverged_rows=None) -> dict:
        """Gymnasium's vector info: every key with its mask ``_key``; rows without the key hold zeros (None)."""
        masks = {False: (rows, bool(rows.any()), bool(rows.all()))}
        if diverged_rows is not None:
            masks[True] = (diverged_rows, bool(diverged_rows.any()), bool(diverged_rows.all()))
        out = {}
        for key, values in info.items():
            mask, some, every = masks[key == "diverged" and diverged_rows is not None]
            if not some:  # no sub-env has the key (all of them reset): absent, as in SyncVectorEnv
                continue
            if not every:
                values = values.copy()
                values[~mask] = None if values.dtype == object else 0
            out[key], out["_" + key] = values, mask.copy()
        return out

    def close_extras(self, **kwargs) -> None:
        self.template.close()


class RollingDiskVectorEnv(RobotVectorEnv):
    """``mjosc/RollingDisk-v0`` batched (:class:`RobotVectorEnv`)."""

    env_class = RollingDiskEnv


class DiffDriveVectorEnv(RobotVectorEnv):
    """``mjosc/DiffDrive-v0`` batched (:class:`RobotVectorEnv`)."""

    env_class = DiffDriveEnv
