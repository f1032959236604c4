"""A differential-drive robot: a TurtleBot3 Burger on a floor (``assets/diffdrive/``).

Two driven wheels (radius 0.033 m, track 0.16 m), two frictionless ball casters
and a free-joint chassis whose centre of mass lies below the axle.  The
planar-locked variant (``chassis="planar"``) is made from the same MJCF in code
(:meth:`DiffDrive._edit_spec` swaps the free joint for x, y, z slides and a yaw
hinge): it cannot pitch or roll, while a free chassis pitches and may tip when
small eps demands more acceleration than the tipping limit.

Presets
-------
``realistic`` is the TurtleBot3 Burger as built; every value and its source:

==========================  =====================  ==================================================
quantity                    value                  source
==========================  =====================  ==================================================
mass                        1 kg (0.9 + 2 x 0.05)  ROBOTIS e-Manual, TurtleBot3 specifications
                                                   ("Weight (+ SBC + Battery + Sensors) 1kg")
wheel radius, track         0.033 m, 0.16 m        e-Manual specifications; turtlebot3_description
                                                   (wheel joints at y = +-0.08, wheel radius 0.033)
wheel servos                Dynamixel XL430-W250   e-Manual, TurtleBot3 appendix "DYNAMIXEL"
servo torque limit          1.5 N m                XL430-W250 stall torque at 12 V, 1.4 A
                                                   (1.4 N m at 11.1 V; same table)
servo velocity loop         kv = 1 N m s/rad       chosen: a 4 ms velocity-loop time constant with
                                                   the armature below (the XL430's PI gains are in
                                                   firmware units without a torque conversion)
geared rotor inertia        armature 0.0033 kg m2  estimate: ~5e-8 kg m2 (a 13 mm cored DC motor's
                                                   rotor, not published for the XL430) x 258.5^2,
                                                   the XL430's gear ratio (e-Manual appendix)
no-load speed               61 rpm at 12 V         e-Manual appendix (57 rpm at 11.1 V); the rim
                                                   speed 6.39 rad/s x 0.033 m = 0.21 m/s is at the
                                                   limit below; the torque's droop towards it is
                                                   not modelled (a constant torque limit)
wheel rim speed limit       0.22 m/s               e-Manual specifications: maximum translational
                                                   velocity 0.22 m/s; the maximum rotational
                                                   velocity 2.84 rad/s is the same limit
                                                   (2.84 x 0.08 = 0.227): |v| + 0.08 |w| <= 0.22
command box v_max, w_max    0.22 m/s, 2.84 rad/s   the same specifications
acceleration limits         2.5 m/s^2, 3.2 rad/s^2 Nav2's velocity smoother and DWB defaults, as
                                                   in the TurtleBot3 navigation2 configurations
command period              34 ms (29.4 Hz)        the OpenCR firmware's motor loop,
                                                   CONTROL_MOTOR_SPEED_FREQUENCY = 30 Hz
                                                   (turtlebot3_core_config.h), rounded to 17
                                                   physics steps of 2 ms
command latency             1 period               one firmware cycle between a cmd_vel and the
                                                   servos (``latency_periods``; applied by
                                                   :meth:`Robot.command_queue`)
tyre on floor               friction 1             rubber on a hard floor (about 1)
contact softness            solref 0.02 1,         MuJoCo's defaults; elliptic cones, impratio 1
                            solimp 0.9 0.95 0.001  (docs/robots.md: creep 0.7 mm/s at the limit turn)
timestep                    2 ms                   implicitfast; halving it changes no slip number
                                                   by more than 0.1 mm/s (docs/robots.md)
==========================  =====================  ==================================================

``ideal`` is tuned so that MuJoCo follows the kinematic model: timestep 0.5 ms,
friction 20, a stiff direct contact (solref -1e6 -3000), an unlimited velocity
servo kv = 0.3 on massless wheels (no armature, no torque limit), no limits, a
2 ms command period, no latency, a 1 kg chassis (1.1 kg in all: the mass its
published numbers were measured with) and the planar chassis by default: with the
ideal contact, the free chassis pitches onto its casters and deviates 0.87 m
(eps = 0.5) and 0.16 m (eps = 1) from the twin over 20 s from (1, 1, 0.5), while
the planar one tracks to 0.6 cm and 3 cm.

Why the geared rotor matters (docs/robots.md, ``scripts/slip_study.py``): a
massless wheel on a stiff servo takes a command jump in one physics step and
then skids until the chassis catches up (lateral slip peaks of 3 cm/s after
within-limit jumps); the rotor's inertia bounds the wheel's acceleration as on
the real robot, and the same jumps leave 1.3 mm/s.

Commands: wheel rates ``(left, right) = ((v - w b/2) / r, (v + w b/2) / r)``,
each wheel's ``ctrlrange`` its rim-speed limit (realistic) or none (ideal).
Sensors: ``axle_pos``/``axle_quat`` at the axle midpoint, ``axle_vel``
(velocimeter), ``axle_gyro`` (the chassis gyro), ``left/right_wheel_rate`` and
``_angle`` (the wheel encoders).
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjosc.errors import MjoscError
from mjosc.physics.robots.base import (CHASSIS, PLANAR_JOINTS, Robot, chassis_joints, check_pose, make_planar,
                                      place_chassis, set_velocity_servo)

# The ideal preset follows the kinematic model, which a pitching chassis cannot do at small eps.
DEFAULT_CHASSIS = {"ideal": "planar", "realistic": "free"}
WHEELS = ("left_wheel", "right_wheel")
MOTORS = ("left_motor", "right_motor")
__all__ = ["DiffDrive", "CHASSIS", "PLANAR_JOINTS", "DEFAULT_CHASSIS"]


class DiffDrive(Robot):
    """The differential drive (a TurtleBot3 Burger) in its scene.

    Parameters (keyword-only)
    -------------------------
    preset: "ideal" (default) or "realistic" (see the module's table).
    chassis: "free" (free joint) or "planar" (no pitch or roll); default "planar"
        for the ideal preset, "free" for the realistic one.
    timestep: override the preset's physics step (s).
    v_max, w_max: override the preset's command limits (None = unlimited).
    friction: override the tyres' sliding friction.
    mass_scale: scale every mass and inertia (1 = the Burger).
    """

    name = "diffdrive"
    scene_file = "diffdrive/scene.xml"
    PRESET_TABLE = {
        "ideal": dict(timestep=5e-4, friction=20.0, solref=(-1e6, -3000.0), kv=0.3, torque_limit=None,
                      armature=0.0, chassis_mass=1.0, v_max=None, w_max=None, control_dt=2e-3),
        "realistic": dict(timestep=2e-3, friction=1.0, solref=(0.02, 1.0), kv=1.0, torque_limit=1.5,
                          armature=0.0033, chassis_mass=0.9, v_max=0.22, w_max=2.84, wheel_speed_max=0.22,
                          accel_max=2.5, alpha_max=3.2, control_dt=0.034, latency_periods=1),
    }

    def __init__(self, *, preset: str = "ideal", chassis: str | None = None, **options):
        if chassis is None:
            chassis = DEFAULT_CHASSIS.get(preset, "free")
        if chassis not in CHASSIS:
            raise MjoscError(f"unknown chassis {chassis!r}; choose one of {', '.join(CHASSIS)}")
        self.chassis = chassis
        super().__init__(preset=preset, **options)

    def _edit_spec(self, spec: mujoco.MjSpec, params: dict) -> None:
        spec.body("chassis").mass = params["chassis_mass"]
        for side in ("left", "right"):
            geom = spec.geom(f"{side}_wheel_contact")
            geom.friction[0] = params["friction"]
            geom.solref = list(params["solref"])
            spec.joint(f"{side}_wheel").armature = params["armature"]
            set_velocity_servo(spec.actuator(f"{side}_motor"), params["kv"], params["torque_limit"])
        if self.chassis == "planar":
            spec.modelname = "diffdrive_planar scene"
            make_planar(spec, "chassis", "chassis")

    def _bind(self, model: mujoco.MjModel) -> None:
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "left_wheel_contact")
        self.radius = float(model.geom_size[gid, 0])
        left = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "left_wheel")
        right = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "right_wheel")
        self.track = float(model.body_pos[left, 1] - model.body_pos[right, 1])
        chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
        self.axle_height = float(model.body_pos[chassis, 2])
        jid = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)
               for n in [*WHEELS, *chassis_joints(self.chassis)]}
        self._qadr = {n: int(model.jnt_qposadr[j]) for n, j in jid.items()}
        self._vadr = {n: int(model.jnt_dofadr[j]) for n, j in jid.items()}
        adr = {n: int(model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, n)])
               for n in ("left_wheel_rate", "right_wheel_rate", "left_wheel_angle", "right_wheel_angle")}
        self.left_rate_adr, self.right_rate_adr = adr["left_wheel_rate"], adr["right_wheel_rate"]
        self.left_angle_adr, self.right_angle_adr = adr["left_wheel_angle"], adr["right_wheel_angle"]

    def travel(self, data: mujoco.MjData) -> float:
        """The wheel encoders' distance: radius x the mean wheel angle (m)."""
        s = data.sensordata
        return 0.5 * self.radius * float(s[self.left_angle_adr] + s[self.right_angle_adr])

    def _ctrl_matrix(self):
        r, half = self.radius, self.track / 2
        return [[1.0 / r, -half / r], [1.0 / r, half / r]]

    def set_pose(self, data: mujoco.MjData, pose, *, v: float = 0.0, w: float = 0.0) -> None:
        """Place the chassis level at ``pose`` moving with (v, w), wheels rolling without slip; mj_forward."""
        q, dq = self._qadr, self._vadr
        data.qvel[:] = 0.0
        place_chassis(data, q, dq, self.chassis, check_pose(pose), self.axle_height, v, w)
        rates = self.ctrl_for(v, w)
        data.qvel[dq["left_wheel"]] = rates[0]
        data.qvel[dq["right_wheel"]] = rates[1]
        data.ctrl[:] = rates
        mujoco.mj_forward(self.model, data)

    def slip_arrays(self, sensordata: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lateral (N,) and longitudinal (N, 2) contact-point slip (m/s) from sensordata rows.

        The velocity, relative to the floor, of the wheel's material point at its
        contact, r below the wheel centre.  Lateral: the axle midpoint's sideways
        velocity plus r * roll rate (a chassis rocking on its tyres moves the axle,
        not the contacts; yawing does not move contacts on the axle line sideways).
        Longitudinal, per wheel: the forward velocity of the contact on the chassis,
        minus r * pitch rate, minus radius * wheel rate.
        """
        s = np.asarray(sensordata)
        forward, lateral = s[:, self.vel_adr], s[:, self.vel_adr + 1]
        roll_rate, pitch_rate, yaw_rate = s[:, self.gyro_adr], s[:, self.gyro_adr + 1], s[:, self.gyro_adr + 2]
        half, r = self.track / 2, self.radius
        contact_forward = forward - r * pitch_rate
        left = contact_forward - half * yaw_rate - r * s[:, self.left_rate_adr]
        right = contact_forward + half * yaw_rate - r * s[:, self.right_rate_adr]
        return lateral + r * roll_rate, np.stack([left, right], axis=-1)

    def slip_from_readings(self, sensors: list) -> tuple[float, float]:
        """:meth:`slip_arrays` of one sensordata list on floats (the same arithmetic, bit for bit); the
        longitudinal slip is the wheel's with the larger magnitude, the left one on a tie or a NaN
        (``np.argmax`` of the magnitudes: the first maximum, NaN counting as one)."""
        v, g, r = self.vel_adr, self.gyro_adr, self.radius
        half = self.track / 2
        contact_forward = sensors[v] - r * sensors[g + 1]
        yaw_rate = sensors[g + 2]
        left = contact_forward - half * yaw_rate - r * sensors[self.left_rate_adr]
        right = contact_forward + half * yaw_rate - r * sensors[self.right_rate_adr]
        right_wins = left == left and (abs(right) > abs(left) or right != right)
        return sensors[v + 1] + r * sensors[g], right if right_wins else left
