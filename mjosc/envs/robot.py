"""The MuJoCo side shared by ``mjosc/RollingDisk-v0`` and ``mjosc/DiffDrive-v0``.

One step: the action becomes (v, w), the robot's ``command`` writes the actuator
commands (clipped to its limits), MuJoCo advances ``frame_skip`` physics steps
(Gymnasium's MuJoCo convention: dt = timestep * frame_skip), and the pose is
read back from the sensors (never from qpos), the heading unwrapped.  A
kinematic twin -- the ideal unicycle driven by the same applied (v, w), integrated
exactly -- runs alongside, so ``info`` shows how far physics departs from the model.
"""

from __future__ import annotations

import math
import os

import mujoco
import numpy as np
import scipy.linalg
from scipy.linalg import lapack as _lapack

from mjosc.unicycle import coords
from mjosc.unicycle.tolerance import position_heading_errors
from mjosc.envs.base import NonholonomicEnv, _arc
from mjosc.errors import MjoscError
from mjosc.physics.robots import make_robot
from mjosc.physics.stepping import advance, check_representable, diverged_one, mujoco_warnings_to

#: Step length the default frame_skip aims at (s): frame_skip = round(DEFAULT_DT / timestep).
DEFAULT_DT = 0.02
#: Action scale when the preset has no limit (the ideal presets): the same as Unicycle-v0.
DEFAULT_V_MAX = 5.0
DEFAULT_W_MAX = 6.0

#: The process whose env first made an OpenGL context.  A process forked from it
#: inherits a GL state that no longer works: rendering there hangs on EGL.
_GL_PROCESS: int | None = None


def _claim_gl() -> None:
    global _GL_PROCESS
    if _GL_PROCESS is not None and _GL_PROCESS != os.getpid():
        raise MjoscError(
            f"this process was forked from process {_GL_PROCESS} after that one rendered with OpenGL, "
            "and EGL cannot render in such a child; start the workers with 'spawn' (e.g. "
            "gymnasium.make_vec(..., vectorization_mode='async', vector_kwargs={'context': 'spawn'})) "
            "or create the vector env before rendering in the parent"
        )
    _GL_PROCESS = os.getpid()


class RobotEnv(NonholonomicEnv):
    """Base of the MuJoCo environments (see :class:`mjosc.envs.rolling_disk.RollingDiskEnv`)."""

    robot_name = ""
    #: the default frame_skip spans the preset's command period (robot.control_dt) where it is longer than DEFAULT_DT
    frame_skip_spans_command_period = False
    #: render_fps at the default dt (DEFAULT_DT = 0.02 s); see NonholonomicEnv.metadata
    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1 / DEFAULT_DT)}

    def __init__(
        self,
        *,
        preset: str = "ideal",
        frame_skip: int | None = None,
        robot_options: dict | None = None,
        v_max: float | None = None,
        w_max: float | None = None,
        render_size=(480, 480),
        camera: str = "track",
        ghost: bool = True,
        traces: bool = True,
        **kwargs,
    ):
        self.robot = make_robot(self.robot_name, preset=preset, **dict(robot_options or {}))
        self.preset = preset
        timestep = self.robot.timestep
        if frame_skip is None:
            step = max(self.robot.control_dt, DEFAULT_DT) if self.frame_skip_spans_command_period else DEFAULT_DT
            frame_skip = max(1, round(step / timestep))
        if int(frame_skip) != frame_skip or frame_skip < 1:
            raise MjoscError(f"frame_skip must be a positive integer, got {frame_skip!r}")
        self.frame_skip = int(frame_skip)
        scale_v = v_max if v_max is not None else (self.robot.v_max or DEFAULT_V_MAX)
        scale_w = w_max if w_max is not None else (self.robot.w_max or DEFAULT_W_MAX)
        super().__init__(dt=timestep * self.frame_skip, v_max=scale_v, w_max=scale_w, **kwargs)
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self.camera = camera
        self.ghost = bool(ghost)
        self.traces = bool(traces)
        self.model = self.robot.model
        self.data = self.robot.make_data()
        self._twin = tuple(self._goal)  # floats: the hot path's arithmetic is scalar
        self._twin_path: list[tuple] = []
        self.warning_messages: list[str] = []  # MuJoCo's warnings (not stdout and MUJOCO_LOG.TXT)
        self._renderer = None  # made on the first render(): no GL context before that
        # for the hot path: live views of the sensors, the warning counters and the actuator commands
        self._sensordata = self.data.sensordata
        self._warning_numbers = self.data.warning.number
        self._ctrl = self.data.ctrl
        self._warning_sink = self.warning_messages.append  # the list is cleared, never replaced
        self._heading = self._goal[2]  # the continuous heading sensed last (rad)
        self._ctrl_matrix_t = self.robot.ctrl_matrix.T
        # a diagonal actuator map (the disk's, ctrl = (v / r, w)) is written on floats: each row's product has
        # one exact zero term, so BLAS's number is the one product, a zero as +0.0 (its sum starts from +0.0)
        matrix = self.robot.ctrl_matrix
        diagonal = matrix.shape == (2, 2) and matrix[0, 1] == 0.0 and matrix[1, 0] == 0.0
        self._ctrl_diagonal = (float(matrix[0, 0]), float(matrix[1, 1])) if diagonal else None
        self._wheel_bound = None  # the rim-speed clip's bound per wheel rate (rad/s), on floats
        if self.robot.wheel_speed_max is not None:
            if self.robot.ctrl_matrix.shape[0] != 2:  # _command's clip is written for two wheels
                raise MjoscError(f"RobotEnv clips the rim speed of two wheels; robot {self.robot_name!r} has "
                                 f"{self.robot.ctrl_matrix.shape[0]} actuators: give its preset no wheel_speed_max")
            self._wheel_bound = tuple(self.robot._ctrl_bound().tolist())
        # Robot.clip_command's np.linalg.solve(ctrl_matrix, rates) is LAPACK's getrf + getrs: the factors once, getrs
        # per step (bitwise the same solution, a fifth of the cost)
        self._ctrl_lu = scipy.linalg.lu_factor(self.robot.ctrl_matrix)

    # -- physics -------------------------------------------------------
    def _read_pose(self, sensors: list) -> tuple[float, float, float]:
        """Robot.read_pose on sensordata as a list (the same arithmetic)."""
        p, q = self.robot.pos_adr, self.robot.quat_adr
        return sensors[p], sensors[p + 1], coords.yaw_from_quaternion(sensors[q], sensors[q + 1], sensors[q + 2],
                                                                      sensors[q + 3], math.atan2)

    def _sensed_pose(self) -> np.ndarray:
        """The pose at a start: the heading wrapped into (-pi, pi] about the goal's (coords.HeadingUnwrapper)."""
        x, y, th = self._read_pose(self._sensordata.tolist())
        self._heading = coords.HeadingUnwrapper(self.goal[2])(th)
        return np.array([x, y, self._heading])

    def _physics_info(self, sensors: list, x: float, y: float) -> dict:
        """Slip (Robot.slip's numbers) from sensordata as a list, and the twin's state; (x, y): the pose reported."""
        lateral, longitudinal = self.robot.slip_from_readings(sensors)
        tx, ty, tth = twin = self._twin
        xg, yg, thg, x1, x2, x3, _, _ = self._goal_frame_brockett(tx, ty, tth)
        position, heading = position_heading_errors(xg, yg, thg)
        return {
            "lateral_slip": lateral,
            "longitudinal_slip": longitudinal,
            "twin_pose": np.array(twin),
            "twin_brockett": np.array([x1, x2, x3]),
            "twin_pose_error": math.sqrt(position * position + heading * heading),
            "twin_deviation": math.hypot(x - tx, y - ty),
            "preset": self.preset,
        }

    def _place(self, pose):
        check_representable(pose, "options['start']")
        mujoco.mj_resetData(self.model, self.data)
        self.warning_messages.clear()
        with mujoco_warnings_to(self.warning_messages):
            self.robot.set_pose(self.data, pose)
        sensed = self._sensed_pose()
        self._twin = tuple(float(c) for c in pose)
        self._twin_path = [self._twin]
        x, y, _ = sensed.tolist()
        return {**self._physics_info(self._sensordata.tolist(), x, y), "sensed_pose": sensed}

    def _command(self, v: float, w: float) -> tuple[float, float, bool]:
        """Robot.command for finite floats (the base checked the action): Robot.clip_command's box and rim-speed
        clips on floats, and Robot.ctrl_for's product written straight into data.ctrl (np.dot into the
        buffer: the same BLAS product, bit for bit; a diagonal map on floats)."""
        robot = self.robot
        vc = v if robot.v_max is None else min(max(v, -robot.v_max), robot.v_max)
        wc = w if robot.w_max is None else min(max(w, -robot.w_max), robot.w_max)
        if self._ctrl_diagonal is not None:
            ctrl, (drive, steer) = self._ctrl, self._ctrl_diagonal
            ctrl[0], ctrl[1] = 0.0 + vc * drive, 0.0 + wc * steer
        else:
            np.dot(np.array((vc, wc)), self._ctrl_matrix_t, out=self._ctrl)
        if self._wheel_bound is not None:
            (left, right), (left_max, right_max) = self._ctrl.tolist(), self._wheel_bound
            left_clipped, right_clipped = min(max(left, -left_max), left_max), min(max(right, -right_max), right_max)
            if left_clipped != left or right_clipped != right:  # the motion that the clipped wheel rates make
                vc, wc = _lapack.dgetrs(*self._ctrl_lu, np.array((left_clipped, right_clipped)))[0].tolist()
                np.dot(np.array((vc, wc)), self._ctrl_matrix_t, out=self._ctrl)
        return vc, wc, vc != v or wc != w

    def _advance(self, v, w):
        v_applied, w_applied, saturated = self._command(v, w)
        # the state was last made consistent by the previous advance or mj_forward at reset;
        # MuJoCo's warnings go to warning_messages (mujoco_warnings_to, without contextlib's cost)
        previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(self._warning_sink)
        try:
            advance(self.model, self.data, self.frame_skip)
        finally:
            mujoco.set_mju_user_warning(previous)
        self._twin = twin = _arc(*self._twin, v_applied, w_applied, self.dt)
        self._twin_path.append(twin)
        sensors = self._sensordata.tolist()
        x, y, th = self._read_pose(sensors)
        # the counters as Python ints (a list): diverged_one's cheapest reads
        reset = diverged_one(self._warning_numbers.tolist()) or not math.isfinite(x + y + th)
        if reset:
            # MuJoCo reset itself (or blew up): report the last good pose and end the episode
            pose = self._pose.copy()
            x, y, _ = pose.tolist()
        else:
            # coords.HeadingUnwrapper's step on a float (th is finite: checked above)
            self._heading = heading = coords.continue_heading(self._heading, th)
            pose = np.array([x, y, heading])
        extra = self._physics_info(sensors, x, y)
        extra["v_applied"], extra["w_applied"], extra["robot_saturated"] = v_applied, w_applied, saturated
        extra["diverged"] = reset
        return pose, extra

    # -- rendering -----------------------------------------------------
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            from mjosc.render.video import RunRenderer

            _claim_gl()
            self._renderer = RunRenderer(self.robot, size=self.render_size, camera=self.camera,
                                         ghost=self.ghost, traces=self.traces)
        path = np.array(self._path)
        return self._renderer.frame(self.data.qpos.copy(), twin_pose=np.array(self._twin) if self.ghost else None,
                                    path_mujoco=path, path_twin=np.array(self._twin_path), goal=self.goal)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()
