"""A simple car (``assets/car/``): the rear-axle bicycle model of :func:`mjosc.systems.kinematic_car`.

A tricycle: two driven rear wheels (radius 0.05 m, track 0.24 m) and one steered
front wheel at the wheelbase L = 0.3 m, on a free (or planar) chassis.  One steered
wheel is the bicycle model exactly, so no Ackermann linkage is needed.  The state
the feedback sees is (x, y, theta, phi): the rear-axle midpoint and heading from the
``axle_pos``/``axle_quat`` sensors and the steering angle from ``steer_angle``.

Commands are (v, phi): the rear-axle speed (m/s) and the steering angle (rad).  The
rear wheels get their own rolling rates, an electronic differential,
``(v (1 - (b/2) tan(phi) / L) / r, v (1 + (b/2) tan(phi) / L) / r)``, so they do not
scrub in a turn; the steering servo is a position loop with ctrl = phi.

Presets
-------
=====================  ==========================  ==========================================
quantity               ideal                       realistic
=====================  ==========================  ==========================================
timestep               0.5 ms                      2 ms
chassis                planar (no pitch or roll)   free
tyre friction          20                          1 (rubber on a hard floor)
contact softness       direct solref -1e6 -3000    MuJoCo's defaults (solref 0.02 1)
wheel servos           kv 5, no torque limit,      kv 0.5 N m s/rad, 1 N m, armature 5e-4
                       no armature
steering servo         kp 200, kv 5, no limit      kp 20 N m/rad, kv 0.5, 1 N m (an RC servo)
steering range         +-0.5 rad                   +-0.5 rad (29 degrees)
speed limit            none                        4 m/s rear-wheel rim speed
command period         2 ms                        10 ms (100 Hz), 1 period latency
=====================  ==========================  ==========================================

The realistic values are those of a 1:10 RC car (2 kg, chosen as typical, not one
product).  ``ideal`` is tuned so that MuJoCo follows the kinematic car: the stiff,
high-friction contact of the other robots' ideal presets and stiff servos.

Sensors: ``axle_pos``, ``axle_quat``, ``axle_vel`` (velocimeter), ``axle_gyro`` at the
rear-axle midpoint; ``front_vel`` (velocimeter in the steering fork's frame, at the
front wheel's centre); ``steer_angle``; the wheel encoders ``left/right/front_wheel_rate``
and ``left/right_wheel_angle``.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from mjosc import checks
from mjosc.errors import MjoscError
from mjosc.physics.robots.base import (CHASSIS, Robot, chassis_joints, check_pose, make_planar, place_chassis,
                                      set_velocity_servo)

__all__ = ["Car", "DEFAULT_CHASSIS"]

DEFAULT_CHASSIS = {"ideal": "planar", "realistic": "free"}
WHEELS = ("left_wheel", "right_wheel", "front_wheel")


class Car(Robot):
    """The car (a 1:10 RC tricycle) in its scene.

    Parameters (keyword-only)
    -------------------------
    preset: "ideal" (default) or "realistic" (see the module's table).
    chassis: "free" or "planar"; default "planar" for the ideal preset, "free" for the realistic one.
    timestep: override the preset's physics step (s).
    v_max: override the rear wheels' rim-speed limit (m/s; None = unlimited).
    friction: override the tyres' sliding friction.
    mass_scale: scale every mass and inertia.

    ``w_max`` is None: the car is steered by its angle, limited to ``steer_max`` (rad).
    """

    name = "car"
    fixed_options = ("w_max",)  # no turn-rate command: it steers by angle
    title = "car"
    scene_file = "car/scene.xml"
    PRESET_TABLE = {
        "ideal": dict(timestep=5e-4, friction=20.0, solref=(-1e6, -3000.0), kv=5.0, torque_limit=None,
                      armature=0.0, steer_kp=200.0, steer_kv=0.7, steer_torque=None, v_max=None, w_max=None,
                      control_dt=2e-3),
        "realistic": dict(timestep=2e-3, friction=1.0, solref=(0.02, 1.0), kv=0.5, torque_limit=1.0,
                          armature=5e-4, steer_kp=20.0, steer_kv=0.25, steer_torque=1.0, v_max=4.0, w_max=None,
                          control_dt=1e-2, latency_periods=1),
    }

    def __init__(self, *, preset: str = "ideal", chassis: str | None = None, v_max: float | None = ...,
                 **options):
        if "w_max" in options:
            raise MjoscError("the car has no turn-rate command (w_max); it steers by angle within steer_max")
        chassis = DEFAULT_CHASSIS.get(preset, "free") if chassis is None else chassis
        self.chassis = checks.choice(chassis, CHASSIS, "chassis")
        super().__init__(preset=preset, v_max=v_max, w_max=None, **options)

    # -- model ----------------------------------------------------------------

    def _edit_spec(self, spec: mujoco.MjSpec, params: dict) -> None:
        for wheel in WHEELS:
            geom = spec.geom(f"{wheel}_contact")
            geom.friction[0] = params["friction"]
            geom.solref = list(params["solref"])
            spec.joint(wheel).armature = params["armature"]
        for side in ("left", "right"):
            set_velocity_servo(spec.actuator(f"{side}_motor"), params["kv"], params["torque_limit"])
        servo = spec.actuator("steer_servo")
        servo.gainprm[0] = params["steer_kp"]
        servo.biasprm[1:3] = [-params["steer_kp"], -params["steer_kv"]]
        servo.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE if params["steer_torque"] is None \
            else mujoco.mjtLimited.mjLIMITED_TRUE
        if params["steer_torque"] is not None:
            servo.forcerange = [-params["steer_torque"], params["steer_torque"]]
        if self.chassis == "planar":
            spec.modelname = "car_planar scene"
            make_planar(spec, "chassis", "chassis")

    def _bind(self, model: mujoco.MjModel) -> None:
        def body_pos(name):
            return model.body_pos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)]

        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "left_wheel_contact")
        self.radius = float(model.geom_size[gid, 0])
        self.track = float(body_pos("left_wheel")[1] - body_pos("right_wheel")[1])
        self.wheelbase = float(body_pos("fork")[0])
        self.axle_height = float(body_pos("chassis")[2])
        steer = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "steer")
        self.steer_max = float(model.jnt_range[steer, 1])
        names = [*WHEELS, "steer", *chassis_joints(self.chassis)]
        jid = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names}
        self._qadr = {n: int(model.jnt_qposadr[j]) for n, j in jid.items()}
        self._vadr = {n: int(model.jnt_dofadr[j]) for n, j in jid.items()}
        self._adr = {n: int(model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, n)])
                     for n in ("steer_angle", "front_vel", "left_wheel_rate", "right_wheel_rate",
                               "front_wheel_rate", "left_wheel_angle", "right_wheel_angle")}
        self.steer_adr = self._adr["steer_angle"]
        self.wheel_speed_max = self.v_max  # the car's speed limit is its rear wheels' rim speed

    def _ctrl_matrix(self):
        """(left, right, steer) per (v, phi) at phi = 0; :meth:`ctrl_for` adds the differential's term."""
        return [[1.0 / self.radius, 0.0], [1.0 / self.radius, 0.0], [0.0, 1.0]]

    def _set_actuator_limits(self, model: mujoco.MjModel) -> None:
        """Rear wheels: their rim-speed limit (or none); steering: the joint's range."""
        bound = None if self.wheel_speed_max is None else self.wheel_speed_max / self.radius
        for index, limit in enumerate((bound, bound, self.steer_max)):
            model.actuator_ctrllimited[index] = limit is not None
            if limit is not None:
                model.actuator_ctrlrange[index] = (-limit, limit)

    # -- sensing ----------------------------------------------------------------

    def read_steer(self, data: mujoco.MjData) -> float:
        """The steering angle phi (rad) from the ``steer_angle`` sensor."""
        return float(data.sensordata[self.steer_adr])

    def read_state(self, data: mujoco.MjData) -> np.ndarray:
        """(x, y, theta, phi): rear-axle midpoint, heading and steering angle, from sensors."""
        return np.array([*self.read_pose(data), self.read_steer(data)])

    # -- actuation ----------------------------------------------------------------

    def clip_command(self, v, phi):
        """(v, phi) within the limits: phi to +-steer_max, then v so that the faster rear wheel
        stays within its rim-speed limit; returns (v, phi, saturated)."""
        v, phi = np.asarray(v, float), np.asarray(phi, float)
        phic = np.clip(phi, -self.steer_max, self.steer_max)
        vc = v
        if self.wheel_speed_max is not None:
            spread = 1.0 + 0.5 * self.track * np.abs(np.tan(phic)) / self.wheelbase
            vc = np.clip(v, -self.wheel_speed_max / spread, self.wheel_speed_max / spread)
        return vc, phic, (vc != v) | (phic != phi)

    def ctrl_for(self, v, phi) -> np.ndarray:
        """(left rate, right rate, steering angle) for (v, phi): the electronic differential; (..., 3)."""
        v, phi = np.broadcast_arrays(np.asarray(v, float), np.asarray(phi, float))
        turn = 0.5 * self.track * np.tan(phi) / self.wheelbase
        return np.stack([v * (1.0 - turn) / self.radius, v * (1.0 + turn) / self.radius, phi], axis=-1)

    # -- placing ----------------------------------------------------------------

    def set_state(self, data: mujoco.MjData, state, *, v: float = 0.0) -> None:
        """Place the car at (x, y, theta, phi) moving at v, every wheel rolling without slip; mj_forward."""
        x, y, theta, phi = checks.finite_vector(state, 4, "car state", what="x, y, theta, phi")
        v = checks.finite_number(v, "v")
        q, dq = self._qadr, self._vadr
        data.qvel[:] = 0.0
        place_chassis(data, q, dq, self.chassis, (x, y, theta), self.axle_height, v,
                      v * math.tan(phi) / self.wheelbase)
        data.qpos[q["steer"]] = phi
        left, right, _ = self.ctrl_for(v, phi)
        data.qvel[dq["left_wheel"]], data.qvel[dq["right_wheel"]] = left, right
        data.qvel[dq["front_wheel"]] = v / (math.cos(phi) * self.radius)  # the front wheel rolls faster
        data.ctrl[:] = self.ctrl_for(v, phi)
        mujoco.mj_forward(self.model, data)

    def set_pose(self, data: mujoco.MjData, pose, *, v: float = 0.0, w: float = 0.0) -> None:
        """Place the car at (x, y, theta) moving at v and yawing at w (the steering angle follows:
        atan(L w / v); straight when w = 0)."""
        x, y, theta = check_pose(pose)
        if w != 0.0 and v == 0.0:
            raise MjoscError("a car cannot yaw standing still (w != 0 with v = 0); give v or use set_state")
        phi = 0.0 if w == 0.0 else math.atan(self.wheelbase * w / v)
        self.set_state(data, (x, y, theta, phi), v=v)

    # -- slip and encoders ---------------------------------------------------------

    def slip_arrays(self, sensordata: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lateral (N,) and longitudinal (N, 3) contact slip (m/s) from sensordata rows.

        Lateral: the larger in magnitude of the rear axle's (its midpoint's sideways
        velocity plus r * roll rate) and the front wheel's (the sideways velocity of its
        centre in the fork's frame).  Longitudinal, per wheel (left, right, front): the
        forward velocity of its contact minus radius * wheel rate.
        """
        s = np.asarray(sensordata)
        a = self._adr
        forward, lateral = s[:, self.vel_adr], s[:, self.vel_adr + 1]
        roll_rate, pitch_rate, yaw_rate = s[:, self.gyro_adr], s[:, self.gyro_adr + 1], s[:, self.gyro_adr + 2]
        half, r = self.track / 2, self.radius
        rear_lateral = lateral + r * roll_rate
        front_lateral = s[:, a["front_vel"] + 1]
        contact_forward = forward - r * pitch_rate
        left = contact_forward - half * yaw_rate - r * s[:, a["left_wheel_rate"]]
        right = contact_forward + half * yaw_rate - r * s[:, a["right_wheel_rate"]]
        front = s[:, a["front_vel"]] - r * s[:, a["front_wheel_rate"]]
        worst = np.where(np.abs(front_lateral) > np.abs(rear_lateral), front_lateral, rear_lateral)
        return worst, np.stack([left, right, front], axis=-1)

    def travel(self, data: mujoco.MjData) -> float:
        """The rear encoders' distance: radius x the mean rear wheel angle (m)."""
        s = data.sensordata
        return 0.5 * self.radius * float(s[self._adr["left_wheel_angle"]] + s[self._adr["right_wheel_angle"]])
