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
``options={"reset_mask": mask}``).  DiffDrive-v0's command latency
(``latency_periods``) is modelled as the single env does: each sub-env's last
commands queued, at rest after a reset.  Rendering and pose sensing
(``sensing``) are not offered (use the sync vector env).

| argument | default | meaning |
|---|---|---|
| num_envs | | robots in the batch |
| max_episode_steps | None | truncate after this many steps (``make_vec`` passes the id's, 1000); the env's own ``episode_steps`` (DiffDrive-v0's) ends episodes too, whichever comes first |
| autoreset_mode | NEXT_STEP | ``AutoresetMode.NEXT_STEP`` or ``DISABLED`` |
| nthread | 0 | batch threads (0: all CPUs) |
| other keywords | | as the single env (preset, frame_skip, goal, eps, ...) |
"""

from __future__ import annotations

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
from mjosc.envs.base import _BELOW_ONE

__all__ = ["RobotVectorEnv", "RollingDiskVectorEnv", "DiffDriveVectorEnv"]

_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED)


def arc_steps(pose: np.ndarray, v: np.ndarray, w: np.ndarray, dt: float) -> np.ndarray:
    """:func:`mjosc.envs.base.arc_step` for N poses (N, 3) at once (the same chord formula); a fresh array."""
    phi = 0.5 * w * dt
    turning = phi != 0.0
    safe = np.where(turning, phi, 1.0)
    chord = v * dt * np.where(turning, np.sin(safe) / safe, 1.0)
    mid = pose[:, 2] + phi
    out = np.empty(pose.shape)
    out[:, 0], out[:, 1], out[:, 2] = pose[:, 0] + chord * np.cos(mid), pose[:, 1] + chord * np.sin(mid), \
        pose[:, 2] + w * dt
    return out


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
        if getattr(self.template.robot, "sensing", None) is not None:
            raise MjoscError("the batched vector env senses ground truth; pass no sensing, "
                             "or use vectorization_mode='sync'")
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
        self._pose, self._twin = np.zeros((n, 3)), np.zeros((n, 3))
        self._steps, self._elapsed, self._held = np.zeros(n, int), np.zeros(n, int), np.zeros(n)
        self._autoreset = np.zeros(n, bool)
        self._all = np.ones(n, bool)
        self._all.flags.writeable = False  # the stepping rows of a step without resets
        self._none = np.zeros(n, bool)
        self._none.flags.writeable = False
        self._scale = np.array([self.template.v_max, self.template.w_max])
        self._ctrl_matrix_t = np.ascontiguousarray(self.robot.ctrl_matrix.T)
        self._goal_cos_sin = (np.cos(self.template._goal[2]), np.sin(self.template._goal[2]))
        self._action_scale = np.empty(n, object)
        self._action_scale[:] = [(self.template.v_max, self.template.w_max)] * n
        self._preset = np.full(n, self.template.preset, dtype=object)
        # DiffDrive-v0's drive limits per sub-env, built once (each info gets copies): None per row, or one array
        # per field (a dict value, which _info lays out as Gymnasium's sync env does: the arrays with their masks)
        limits = getattr(self.template, "drive_limits", None)
        if not hasattr(self.template, "drive_limits"):
            self._drive_limits = None
        elif limits is None:
            self._drive_limits = np.array([None] * n, dtype=object)
        else:
            self._drive_limits = {key: np.full(n, value) for key, value in limits.items()}
        self._latency = np.full(n, getattr(self.template, "latency_periods", 0))
        # DiffDrive-v0's command latency: the (v, w) of the last latency_periods steps, oldest first
        self._pending = np.zeros((getattr(self.template, "latency_periods", 0), n, 2))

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
        self._pending[:, ids] = 0.0  # at rest until the first command arrives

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
        return obs, self._info(info, mask)

    # -- stepping -------------------------------------------------------
    def _sense(self, reset, keep, reading=None) -> np.ndarray:
        """Poses (N, 3), a fresh array, heading continued from the last pose's (the goal's after a reset);
        rows ``keep`` keep their last pose (a failed simulation, or a sub-env not part of a partial reset).
        ``reading``: :meth:`_read` of the current sensors, when the caller has it."""
        x, y, raw = self._read() if reading is None else reading
        previous = self._pose[:, 2] if not reset.any() else np.where(reset, self.template.goal[2], self._pose[:, 2])
        pose = np.empty((self.num_envs, 3))
        pose[:, 0], pose[:, 1], pose[:, 2] = x, y, coords.continue_heading(previous, raw)
        if keep.any():
            pose[keep] = self._pose[keep]
        self._pose = pose
        return pose

    def _read(self):
        """(x, y, yaw) of every simulation from the sensors (N,) each."""
        s, p, q = self._sensors, self.robot.pos_adr, self.robot.quat_adr
        return s[:, p], s[:, p + 1], coords.yaw_from_quaternion(s[:, q], s[:, q + 1], s[:, q + 2], s[:, q + 3])

    def step(self, actions):
        actions = np.asarray(actions, dtype=float)
        if actions.shape != (self.num_envs, 2) or not np.isfinite(actions).all():
            raise MjoscError(f"actions must be ({self.num_envs}, 2) finite numbers scaled to [-1, 1], "
                             f"got shape {actions.shape}")
        if self.autoreset_mode is AutoresetMode.DISABLED and self._autoreset.any():
            raise MjoscError("a sub-env's episode ended: reset it with options={'reset_mask': mask} first")
        resetting = self._autoreset if self.autoreset_mode is AutoresetMode.NEXT_STEP else self._none
        every = not resetting.any()  # the common step: no sub-env resets, no masks to apply
        if not every:
            resetting = resetting.copy()  # placing them clears the flags
        stepping = self._all if every else ~resetting
        clipped = np.minimum(np.maximum(actions, -1.0), 1.0)  # np.clip's value, without its wrapper's cost
        commanded, wanted = actions * self._scale, clipped * self._scale
        if len(self._pending):  # the command given latency_periods steps ago reaches the wheels now
            wanted = self._delayed(wanted, stepping, every)
        v, w, robot_saturated = self.robot.clip_command(wanted[:, 0], wanted[:, 1])
        saturated = (clipped != actions).any(axis=1) | robot_saturated
        self._advance(v, w, stepping, every)
        reading = self._read()
        failed = self._failed(reading) if every else stepping & self._failed(reading)
        pose = self._sense(resetting, failed, reading)
        if not every:
            keep = stepping.astype(float)
            v, w, saturated = v * keep, w * keep, saturated & stepping
            commanded = commanded * keep[:, None]
        obs, info = self._observe(pose, v, w, commanded[:, 0], commanded[:, 1], saturated, failed)
        reward = -(info["V"] + self.template.effort_weight * (v * v + w * w)) * self.template.dt
        if not every:
            reward[resetting] = 0.0
        terminated, truncated = self._episode_ends(info, stepping, failed, every)
        self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, self._info(info, self._all, None if every else stepping)

    def _delayed(self, wanted, stepping, every: bool) -> np.ndarray:
        """Queue the stepping sub-envs' commands; return the ones due now (the oldest queued)."""
        pending = self._pending
        queued = np.concatenate([pending[1:], wanted[None]])
        if not every:
            queued[:, ~stepping] = pending[:, ~stepping]
        self._pending = queued
        return pending[0]

    def _advance(self, v, w, stepping, every: bool) -> None:
        """Integrate the stepping sub-envs' twins, command and step them; place the resetting ones anew."""
        frame_skip, dt = self.template.frame_skip, self.template.dt
        if every:
            self._twin = arc_steps(self._twin, v, w, dt)
            self._ctrl[:] = self._ctrl_for(v, w)
            self._steps += 1
            self._elapsed += 1
        else:
            self._twin[stepping] = arc_steps(self._twin[stepping], v[stepping], w[stepping], dt)
            self._ctrl[stepping] = self._ctrl_for(v, w)[stepping]
            self._steps[stepping] += 1
            self._elapsed[stepping] += 1
        previous = mujoco.get_mju_user_warning()  # MuJoCo's warnings into warning_messages (no contextlib)
        mujoco.set_mju_user_warning(self.warning_messages.append)
        try:
            if every:
                advance_batch(self.batch, frame_skip)
            else:
                self.batch.step(ids=np.flatnonzero(stepping), nstep=frame_skip, stage=mujoco.mjtStage.mjSTAGE_VEL)
        finally:
            mujoco.set_mju_user_warning(previous)
        if not every:
            ids = np.flatnonzero(~stepping)
            self._seed(ids, None)
            self._place(ids, self._starts(ids, {}))

    def _ctrl_for(self, v, w) -> np.ndarray:
        """Robot.ctrl_for row by row: (1, 2) @ (2, nu) products are bitwise the single env's commands
        (one (N, 2) @ (2, nu) product rounds differently, and contact dynamics amplify it)."""
        vw = np.empty((self.num_envs, 1, 2))
        vw[:, 0, 0], vw[:, 0, 1] = v, w
        return np.matmul(vw, self._ctrl_matrix_t)[:, 0, :]

    def _failed(self, reading) -> np.ndarray:
        """MuJoCo reset the simulation, or its pose (``reading``, :meth:`_read`) is no longer finite."""
        x, y, raw = reading
        return diverged(self.batch.warning[:, :, 1]) | ~np.isfinite(x + y + raw)

    def _episode_ends(self, info, stepping, failed, every: bool):
        dt, hold = self.template.dt, self.template.hold_time
        inside = info["in_tolerance"]
        held = np.where(inside, self._held + dt, 0.0)
        self._held = held if every else np.where(stepping, held, self._held)
        terminated = inside & (self._held >= hold - 1e-9) & ~failed
        truncated = failed.copy()
        if self.template.episode_steps is not None:  # the env's own episode end (DiffDrive-v0's), as RobotEnv.step
            ended = self._steps >= self.template.episode_steps
            truncated |= ended
            terminated &= ~ended
        if self.max_episode_steps is not None:
            truncated |= self._elapsed >= self.max_episode_steps  # gymnasium's TimeLimit
        if not every:
            terminated &= stepping
            truncated &= stepping
        return terminated, truncated

    # -- observations and infos ----------------------------------------
    def _observe(self, pose, v, w, v_cmd, w_cmd, saturated, failed):
        """Observations (N, 8) float32 and the info arrays of every sub-env (RobotEnv's keys), each fresh."""
        env, n = self.template, self.num_envs
        # the poses and the twins' poses (rows n:) through the goal frame, Brockett map and errors at once
        frames, cos, sin = self._goal_frame(np.concatenate([pose, self._twin]))
        brocketts = self._brockett(frames, cos, sin)
        positions, headings, pose_errors = self._errors(frames)
        frame, brockett, position, heading = frames[:n], brocketts[:n], positions[:n], headings[:n]
        xg, yg = frame[:, 0], frame[:, 1]
        time = self._steps * env.dt
        ratio = time / env.eps  # the phase from the step count: base.phase_of_steps on arrays
        obs = np.empty((n, 8), np.float32)
        obs[:, 0], obs[:, 1], obs[:, 2], obs[:, 3] = xg, yg, cos[:n], sin[:n]
        obs[:, 4:7] = brockett
        obs[:, 7] = np.minimum(np.maximum(ratio - np.floor(ratio + 1e-9), 0.0), _BELOW_ONE)
        x1, x2, x3 = brockett[:, 0], brockett[:, 1], brockett[:, 2]
        info = {
            "time": time, "dt": np.full(n, env.dt), "eps": np.full(n, env.eps),
            "action_scale": self._action_scale.copy(), "pose": pose.copy(), "pose_goal": frame,
            "brockett": brockett, "position_error": position, "heading_error": heading,
            "pose_error": pose_errors[:n],
            "V": 0.5 * env.gamma * (x1 * x1 + x2 * x2 + x3 * x3), "v": v, "w": w, "v_command": v_cmd,
            "w_command": w_cmd, "saturated": saturated,
            "in_tolerance": (position <= env.tol_position) & (heading <= env.tol_heading),
        }
        self._physics_info(pose, info)
        info["twin_brockett"], info["twin_pose_error"] = brocketts[n:], pose_errors[n:]
        if self._drive_limits is not None:  # DiffDrive-v0's limits and latency, the same for every sub-env
            limits = self._drive_limits
            info["drive_limits"] = limits.copy() if isinstance(limits, np.ndarray) else \
                {key: values.copy() for key, values in limits.items()}
            info["latency_periods"] = self._latency.copy()
        if failed is not None:
            info["diverged"] = failed
        return obs, info

    def _goal_frame(self, pose):
        """Goal-frame poses (M, 3) of world poses (M, 3) (coords.rotate_to_goal), cos, sin of their headings."""
        (gx, gy, gth), (cos_goal, sin_goal) = self.template._goal, self._goal_cos_sin
        frame = np.empty(pose.shape)
        frame[:, 0], frame[:, 1] = coords.rotate_to_goal(pose[:, 0] - gx, pose[:, 1] - gy, cos_goal, sin_goal)
        np.subtract(pose[:, 2], gth, out=frame[:, 2])
        return frame, np.cos(frame[:, 2]), np.sin(frame[:, 2])

    def _brockett(self, frame, cos, sin) -> np.ndarray:
        """Brockett states (M, 3) of goal-frame poses (coords.brockett_components), given cos, sin of headings."""
        x, y, th = frame[:, 0], frame[:, 1], frame[:, 2]
        along, across = x * cos + y * sin, x * sin - y * cos
        out = np.empty(frame.shape)
        out[:, 0], out[:, 1], out[:, 2] = th, along, 2.0 * across - th * along
        return out

    @staticmethod
    def _errors(frame):
        """Position and heading errors (tolerance.pose_errors) and sqrt(p^2 + h^2) of goal-frame poses."""
        position, heading = pose_errors(frame)
        return position, heading, np.sqrt(position * position + heading * heading)

    def _physics_info(self, pose, info: dict) -> None:
        lateral, longitudinal = self.robot.slip_arrays(self._sensors)
        if np.ndim(longitudinal) > 1:  # per wheel: the largest (signed), as Robot.slip
            longitudinal = longitudinal[np.arange(len(longitudinal)), np.argmax(np.abs(longitudinal), axis=1)]
        twin = self._twin
        info.update({
            "lateral_slip": np.array(lateral, float), "longitudinal_slip": np.array(longitudinal, float),
            "twin_pose": twin.copy(), "twin_deviation": np.hypot(pose[:, 0] - twin[:, 0], pose[:, 1] - twin[:, 1]),
            "preset": self._preset.copy(),
        })

    @classmethod
    def _info(cls, info: dict, rows, diverged_rows=None) -> dict:
        """Gymnasium's vector info: every key with its mask ``_key`` (rows of one fresh block of masks);
        rows without the key hold zeros (None); a key no sub-env has is absent, as in SyncVectorEnv.
        ``diverged_rows``: the rows that have the key "diverged" (the others have ``rows``)."""
        keys = list(info)
        masks = np.empty((len(keys), len(rows)), bool)
        masks[:] = rows
        some, every = bool(rows.any()), bool(rows.all())
        out = {}
        for key, mask in zip(keys, masks):
            values, present, full = info[key], some, every
            if key == "diverged" and diverged_rows is not None:
                mask[:] = diverged_rows
                present, full = bool(diverged_rows.any()), bool(diverged_rows.all())
            if not present:
                continue
            if isinstance(values, dict):  # laid out as its own info: its fields' arrays and masks
                values = cls._info(values, mask)
            elif not full:
                values = values.copy()
                values[~mask] = None if values.dtype == object else 0
            out[key], out["_" + key] = values, mask
        return out

    def close_extras(self, **kwargs) -> None:
        self.template.close()


class RollingDiskVectorEnv(RobotVectorEnv):
    """``mjosc/RollingDisk-v0`` batched (:class:`RobotVectorEnv`)."""

    env_class = RollingDiskEnv


class DiffDriveVectorEnv(RobotVectorEnv):
    """``mjosc/DiffDrive-v0`` batched (:class:`RobotVectorEnv`)."""

    env_class = DiffDriveEnv
