"""What every mjosc MuJoCo robot shares: loading the scene, presets, sensors, commands.

A robot is a unicycle: it is commanded with a forward speed ``v`` (m/s) and a
turning rate ``w`` (rad/s), which become actuator commands through a constant
matrix (``ctrl = ctrl_matrix @ (v, w)``: both robots' maps are linear).  The
pose is read from MJCF sensors only (``framepos``/``framequat`` at the axle
midpoint site), never from ``qpos``.

A robot is built from its MJCF (``assets/<robot>/scene.xml``) as a
:class:`mujoco.MjSpec`; the preset (and a model variant such as the planar
chassis) edits the spec before it is compiled, so everything the compiler
derives from masses and inertias (e.g. the contacts' impedance scaling) matches
the simulated robot.
"""

from __future__ import annotations

import collections
import math
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from mjosc import checks
from mjosc.errors import MjoscError
from mjosc.physics.names import CHASSIS, PRESETS
from mjosc.unicycle.coords import yaw_from_quaternion


def _assets_root():
    try:
        return resources.files("mjosc.assets")
    except ModuleNotFoundError:  # a bare checkout on sys.path: assets/ beside mjosc/
        return Path(__file__).resolve().parents[3] / "assets"


def asset_path(filename: str):
    """Context manager giving a real file path of an MJCF asset (e.g. ``"diffdrive/scene.xml"``).

    An installed mjosc (wheel or editable) has the assets as the package
    ``mjosc.assets``; a bare source checkout on ``sys.path`` has them in the
    top-level ``assets/`` beside the ``mjosc/`` folder.
    """
    return resources.as_file(_assets_root().joinpath(*filename.split("/")))


def load_spec(filename: str) -> mujoco.MjSpec:
    """Parse an MJCF asset of the package into an editable spec (includes resolve next to it)."""
    with asset_path(filename) as path:
        if not path.exists():
            raise MjoscError(f"MJCF asset {filename!r} is missing from mjosc.assets; reinstall mjosc")
        return mujoco.MjSpec.from_file(str(path))


def load_model(filename: str) -> mujoco.MjModel:
    """Compile an MJCF asset of the package as it is written."""
    return load_spec(filename).compile()


def check_preset(preset: str) -> str:
    if preset not in PRESETS:
        raise MjoscError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    return preset


def _limit(value, name: str):
    if value is None:
        return None
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise MjoscError(f"{name} must be a positive finite number or None (unlimited), got {value!r}")
    return value


def set_velocity_servo(actuator, kv: float, torque_limit: float | None) -> None:
    """Make a spec actuator a velocity loop ``kv (ctrl - rate)``, optionally torque-limited."""
    actuator.gainprm[0] = kv
    actuator.biasprm[2] = -kv
    if torque_limit is None:
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
    else:
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = [-torque_limit, torque_limit]


class Robot:
    """Base class: a MuJoCo unicycle-like robot in its scene.

    Subclasses set ``name``, ``scene_file``, ``PRESET_TABLE`` and implement
    :meth:`_edit_spec`, :meth:`_bind`, :meth:`_ctrl_matrix`, :meth:`set_pose`,
    :meth:`slip_arrays` and :meth:`travel`.

    Options (keyword-only, defaults from the preset): ``timestep`` (s),
    ``v_max``/``w_max`` (None = unlimited), ``friction`` (the wheel contacts'
    sliding friction), ``mass_scale`` (every body's mass and inertia times this).

    Attributes
    ----------
    model: mujoco.MjModel of the scene (floor, light, cameras "track" and "overview").
    timestep: physics step (s).
    v_max, w_max: command limits (m/s, rad/s); None means unlimited.
    wheel_speed_max: the wheels' rim-speed limit (m/s) or None; a diff drive's
        wheels then satisfy ``|v| + (track / 2) |w| <= wheel_speed_max``.
    accel_max, alpha_max: acceleration limits for the commands (m/s^2, rad/s^2)
        or None: what a controller should respect (the robot does not enforce them).
    control_dt: the preset's command period (s): each command is held that long.
    speed_lead: where in each held period an eq. S1 loop takes the pose in v = u2 + across u1:
        0 its start (default), 0.5 its midpoint (:func:`mjosc.physics.control.command`).
    latency_periods: command latency of the preset, in control periods; applied
        by :class:`CommandQueue` (``robot.command_queue()``), not by :meth:`command`.
    sensing: None (ground truth, the default) or a :class:`~mjosc.physics.robots.sensing.PoseSensing`
        used by :meth:`measure_pose`.
    ctrl_matrix: (nu, 2) with ctrl = ctrl_matrix @ (v, w).
    """

    name = "robot"
    scene_file = ""
    PRESET_TABLE: dict = {}
    #: Options of :class:`Robot` that a robot sets itself (not options of ``make_robot``).
    fixed_options: tuple = ()

    def __init__(self, *, preset: str = "ideal", timestep: float | None = None,
                 v_max: float | None = ..., w_max: float | None = ...,
                 friction: float | None = None, mass_scale: float = 1.0):
        self.preset = check_preset(preset)
        params = dict(self.PRESET_TABLE[self.preset])
        if timestep is not None:
            params["timestep"] = checks.positive_number(timestep, "timestep")
        if friction is not None:
            params["friction"] = checks.positive_number(friction, "friction")
        params["mass_scale"] = checks.positive_number(mass_scale, "mass_scale")
        self.v_max = _limit(params["v_max"] if v_max is ... else v_max, "v_max")
        self.w_max = _limit(params["w_max"] if w_max is ... else w_max, "w_max")
        self.wheel_speed_max = params.get("wheel_speed_max")
        self.accel_max = params.get("accel_max")
        self.alpha_max = params.get("alpha_max")
        self.latency_periods = int(params.get("latency_periods", 0))
        self.params = params
        spec = load_spec(self.scene_file)
        self._edit_spec(spec, params)
        if params["mass_scale"] != 1.0:
            _scale_masses(spec, params["mass_scale"])
        model = spec.compile()
        model.opt.timestep = params["timestep"]
        self.model = model
        self.timestep = float(model.opt.timestep)
        self.control_dt = float(params["control_dt"])
        self.speed_lead = float(params.get("speed_lead", 0.0))
        self._bind(model)
        self.ctrl_matrix = np.asarray(self._ctrl_matrix(), float)
        self._set_actuator_limits(model)
        self.pos_adr = self._sensor_adr("axle_pos")
        self.quat_adr = self._sensor_adr("axle_quat")
        self.vel_adr = self._sensor_adr("axle_vel")
        self.gyro_adr = self._sensor_adr("axle_gyro")
        self.sensing = None

    # -- model helpers ------------------------------------------------------

    def _sensor_adr(self, name: str) -> int:
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, name)
        if sid < 0:
            raise MjoscError(f"sensor {name!r} missing from {self.scene_file}")
        return int(self.model.sensor_adr[sid])

    def _ctrl_bound(self):
        """Per-actuator |ctrl| bound: the image of the (v, w) box, or the wheels' rim-speed limit."""
        if self.wheel_speed_max is not None:
            return np.full(len(self.ctrl_matrix), self.wheel_speed_max / self.radius)
        if self.v_max is None or self.w_max is None:
            return None
        return np.abs(self.ctrl_matrix) @ np.array([self.v_max, self.w_max])

    def _set_actuator_limits(self, model: mujoco.MjModel) -> None:
        """ctrlrange = the bound of :meth:`_ctrl_bound` (what :meth:`clip_command` applies too)."""
        bound = self._ctrl_bound()
        self._bound = bound
        if bound is None:
            model.actuator_ctrllimited[:] = 0
            return
        model.actuator_ctrllimited[:] = 1
        model.actuator_ctrlrange[:, 0] = -bound
        model.actuator_ctrlrange[:, 1] = bound

    # -- sensing ------------------------------------------------------------

    def read_pose(self, data: mujoco.MjData) -> tuple[float, float, float]:
        """(x, y, theta) of the axle midpoint from sensordata (ground truth); theta in (-pi, pi]."""
        s = data.sensordata
        p, q = self.pos_adr, self.quat_adr
        theta = yaw_from_quaternion(s[q], s[q + 1], s[q + 2], s[q + 3], math.atan2)
        return float(s[p]), float(s[p + 1]), theta

    def read_velocity(self, data: mujoco.MjData) -> tuple[float, float, float]:
        """(forward, lateral, yaw rate) of the axle midpoint, in the robot frame, from sensors."""
        s = data.sensordata
        return float(s[self.vel_adr]), float(s[self.vel_adr + 1]), float(s[self.gyro_adr + 2])

    def read_yaw_rate(self, data: mujoco.MjData) -> float:
        """The chassis gyro's yaw rate (rad/s)."""
        return float(data.sensordata[self.gyro_adr + 2])

    def reset_sensing(self, data: mujoco.MjData, t: float = 0.0) -> None:
        """Start the pose sensing (if any) from the current state; call after :meth:`set_pose`."""
        if self.sensing is not None:
            self.sensing.reset(self, data, t)

    def measure_pose(self, data: mujoco.MjData, t: float) -> tuple[float, float, float]:
        """The pose the controller sees at time t: ground truth, or ``self.sensing``'s estimate.

        Call once per control period, after :meth:`reset_sensing`.
        """
        if self.sensing is None:
            return self.read_pose(data)
        return self.sensing.measure(data, t)

    # -- actuation ----------------------------------------------------------

    def clip_command(self, v, w):
        """Clip (v, w) (arrays or scalars) to the limits; returns (v, w, saturated).

        First the (v, w) box, then each wheel's rim-speed limit (as the
        actuators' ctrlrange does): the result is the motion the robot commands.
        """
        v = np.asarray(v, float)
        w = np.asarray(w, float)
        vc = v if self.v_max is None else np.clip(v, -self.v_max, self.v_max)
        wc = w if self.w_max is None else np.clip(w, -self.w_max, self.w_max)
        if self.wheel_speed_max is not None:
            ctrl = self.ctrl_for(vc, wc)
            clipped = np.clip(ctrl, -self._bound, self._bound)
            vw = np.linalg.solve(self.ctrl_matrix, clipped[..., None])[..., 0] if ctrl.ndim > 1 else \
                np.linalg.solve(self.ctrl_matrix, clipped)
            changed = np.any(clipped != ctrl, axis=-1)
            vc = np.where(changed, vw[..., 0], vc)
            wc = np.where(changed, vw[..., 1], wc)
        saturated = (vc != v) | (wc != w)
        return vc, wc, saturated

    def ctrl_for(self, v, w) -> np.ndarray:
        """Actuator commands for (already clipped) (v, w); vectorized: (..., nu)."""
        vw = np.stack(np.broadcast_arrays(np.asarray(v, float), np.asarray(w, float)), axis=-1)
        return vw @ self.ctrl_matrix.T

    def command(self, data: mujoco.MjData, v: float, w: float) -> tuple[float, float, bool]:
        """Write ctrl for (v, w) now, clipped to the limits; returns (v_applied, w_applied, saturated)."""
        v, w = float(v), float(w)
        if not (math.isfinite(v) and math.isfinite(w)):
            raise MjoscError(f"commands must be finite, got v={v!r}, w={w!r}")
        vc, wc, sat = self.clip_command(v, w)
        data.ctrl[:] = self.ctrl_for(vc, wc)
        return float(vc), float(wc), bool(sat)

    def command_queue(self, latency_periods: int | None = None) -> "CommandQueue":
        """A :class:`CommandQueue` with the preset's latency (or ``latency_periods``)."""
        return CommandQueue(self, self.latency_periods if latency_periods is None else latency_periods)

    # -- subclass API -------------------------------------------------------

    def _edit_spec(self, spec: mujoco.MjSpec, params: dict) -> None:  # pragma: no cover - abstract
        raise MjoscError(f"{type(self).__name__} does not define its presets")

    def _bind(self, model: mujoco.MjModel) -> None:  # pragma: no cover - abstract
        raise MjoscError(f"{type(self).__name__} does not read its model")

    def _ctrl_matrix(self):  # pragma: no cover - abstract
        raise MjoscError(f"{type(self).__name__} does not define its actuator map")

    def set_pose(self, data: mujoco.MjData, pose, *, v: float = 0.0, w: float = 0.0) -> None:  # pragma: no cover
        raise MjoscError(f"{type(self).__name__} cannot be placed")

    def slip_arrays(self, sensordata: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - abstract
        """Lateral (N,) and longitudinal (N,) or (N, wheels) contact slip (m/s) from sensordata rows."""
        raise MjoscError(f"{type(self).__name__} does not measure slip")

    def _slip_of_row(self, row: np.ndarray) -> tuple[float, float]:
        """(lateral, longitudinal) slip of one sensordata row (1, nsensordata); longitudinal is the
        largest wheel's (signed), the first one on a tie."""
        lat, lon = self.slip_arrays(row)
        lon = np.atleast_1d(np.asarray(lon)[0])
        return float(lat[0]), float(lon[int(np.argmax(np.abs(lon)))])

    def slip(self, data: mujoco.MjData) -> tuple[float, float]:
        """(lateral, longitudinal) slip now; longitudinal is the largest wheel's (signed)."""
        return self._slip_of_row(np.asarray(data.sensordata)[None])

    def slip_from_readings(self, sensors: list) -> tuple[float, float]:
        """:meth:`slip`'s numbers from sensordata as a list (``data.sensordata.tolist()``): one robot's hot loop.

        This fallback goes through :meth:`slip_arrays`; the robots override it with the same
        arithmetic on floats.
        """
        return self._slip_of_row(np.array(sensors, float)[None])

    def travel(self, data: mujoco.MjData) -> float:  # pragma: no cover - abstract
        """Distance rolled so far by the axle midpoint according to the wheel encoders (m)."""
        raise MjoscError(f"{type(self).__name__} has no wheel encoders")

    @classmethod
    def variant(cls, preset: str, params: dict, **model_options) -> "Robot":
        """This robot with the preset's parameter table replaced by ``params`` (a study of one setting),
        and fields of ``model.opt`` set from ``model_options`` (e.g. ``noslip_iterations=10``)."""
        class Variant(cls):
            PRESET_TABLE = {**cls.PRESET_TABLE, check_preset(preset): dict(params)}

        Variant.__name__ = cls.__name__
        robot = Variant(preset=preset)
        for name, value in model_options.items():
            setattr(robot.model.opt, name, value)
        return robot

    def make_data(self) -> mujoco.MjData:
        return mujoco.MjData(self.model)

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(preset={self.preset!r}, timestep={self.timestep:g}, "
                f"v_max={self.v_max}, w_max={self.w_max})")


class CommandQueue:
    """Commands that reach the actuators ``latency_periods`` control periods late.

    Call :meth:`command` once per control period instead of ``robot.command``:
    it writes the command given ``latency_periods`` calls earlier (before the
    first ones: the command of :meth:`reset`, e.g. the start's) and returns what
    it applied, as ``robot.command`` does.  With latency 0 it is ``robot.command``.
    """

    def __init__(self, robot: Robot, latency_periods: int = 0):
        self.robot = robot
        self.latency_periods = checks.whole_number(latency_periods, "latency_periods", minimum=0)
        self.reset()

    def reset(self, v: float = 0.0, w: float = 0.0) -> None:
        """Empty the queue: the next ``latency_periods`` periods apply (v, w)."""
        self._pending = collections.deque([(float(v), float(w))] * self.latency_periods)

    def command(self, data: mujoco.MjData, v: float, w: float) -> tuple[float, float, bool]:
        self._pending.append((float(v), float(w)))
        return self.robot.command(data, *self._pending.popleft())


#: Parameters a compiled robot model (or one row of a ``mujoco.batch.Batch``) takes without a
#: rebuild: the wheels' sliding friction, a factor on every body's mass and inertia.
MODEL_PARAMS = ("friction", "mass_scale")


def apply_model_params(field, base: mujoco.MjModel, params: dict) -> None:
    """Write checked ``params`` (keys from :data:`MODEL_PARAMS`) into the model fields ``field(name)``
    returns: a compiled model's own arrays or a batch row's.

    The one place these parameters reach a compiled model (a run's, a batch row's, a sweep's);
    the robot's own ``friction`` and ``mass_scale`` options edit its spec before compiling.  After
    a mass change the caller recomputes the derived constants (``mj_setConst``, ``Batch.set_const``).
    """
    if "friction" in params:
        # a contact takes the higher-priority geom's friction (the wheels' over the floor's) and an
        # explicit pair its own (the disk's tyre-floor pair: both tangential directions)
        field("geom_friction")[:, 0] = params["friction"]
        if base.npair:
            field("pair_friction")[:, :2] = params["friction"]
    if "mass_scale" in params:
        field("body_mass")[1:] = base.body_mass[1:] * params["mass_scale"]
        field("body_inertia")[1:] = base.body_inertia[1:] * params["mass_scale"]


def _scale_masses(spec: mujoco.MjSpec, scale: float) -> None:
    for body in spec.bodies:
        if body.name != "world":
            body.mass *= scale
            body.inertia = [scale * value for value in body.inertia]


#: The planar chassis' joints (name, kind, axis): x, y, z slides and a yaw hinge, no pitch or roll.
PLANAR_JOINTS = (("slide_x", "slide", (1, 0, 0)), ("slide_y", "slide", (0, 1, 0)),
                 ("slide_z", "slide", (0, 0, 1)), ("yaw", "hinge", (0, 0, 1)))


def make_planar(spec: mujoco.MjSpec, body_name: str, free_joint: str) -> None:
    """Swap the body's free joint for the :data:`PLANAR_JOINTS` (a chassis that cannot pitch or roll)."""
    body = spec.body(body_name)
    spec.delete(spec.joint(free_joint))
    kinds = {"slide": mujoco.mjtJoint.mjJNT_SLIDE, "hinge": mujoco.mjtJoint.mjJNT_HINGE}
    for name, kind, axis in PLANAR_JOINTS:
        body.add_joint(name=name, type=kinds[kind], axis=list(axis))


def chassis_joints(chassis: str) -> list[str]:
    """The joint names of a "free" (one free joint named chassis) or "planar" chassis."""
    return ["chassis"] if chassis == "free" else [j[0] for j in PLANAR_JOINTS]


def place_chassis(data: mujoco.MjData, qadr: dict, vadr: dict, chassis: str, pose, height: float,
                  v: float, w: float) -> None:
    """Chassis at (x, y, theta), level at ``height``, moving forward at v and yawing at w."""
    x, y, theta = pose
    if chassis == "free":
        a, b = qadr["chassis"], vadr["chassis"]
        data.qpos[a:a + 3] = (x, y, height)
        data.qpos[a + 3:a + 7] = (math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2))
        # free joint: linear velocity in the world frame, angular in the body frame
        data.qvel[b:b + 3] = (v * math.cos(theta), v * math.sin(theta), 0.0)
        data.qvel[b + 5] = w
        return
    for name, value in (("slide_x", x), ("slide_y", y), ("slide_z", 0.0), ("yaw", theta)):
        data.qpos[qadr[name]] = value
    data.qvel[vadr["slide_x"]] = v * math.cos(theta)
    data.qvel[vadr["slide_y"]] = v * math.sin(theta)
    data.qvel[vadr["yaw"]] = w


def check_pose(pose, name: str = "pose") -> tuple[float, float, float]:
    x, y, theta = checks.pose(pose, name)
    return float(x), float(y), float(theta)
