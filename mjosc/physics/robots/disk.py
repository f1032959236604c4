"""A vertical disk rolling on a plane (``assets/rolling_disk/``): the closest MuJoCo gets to a unicycle.

The carriage slides in x, y, z and is steered about the vertical; the wheel
spins about its axle.  It stays upright (no roll or pitch joint) and rolls
without slipping only as far as the friction contact makes it.

Presets
-------
The tyre-floor contact is the explicit ``<contact><pair name="tyre_floor">`` of
``scene.xml`` (its parameters replace the geoms'): a pair alone can give the
friction rows their own reference (``solreffriction``) apart from the normal row.

==========  ========  ========  ==================  ===================  ==========  ==============  ========
preset      timestep  friction  normal solref       friction rows        kv drive,   limits v, w     commands
                                                                         steer                       every
==========  ========  ========  ==================  ===================  ==========  ==============  ========
ideal       0.5 ms    100       direct -1e6 -3000   as the normal row    20, 150     none            2 ms
realistic   1 ms      1         0.02 1 (MuJoCo's)   deadbeat -1 -1055.6  30, 20      2 m/s, 8 rad/s  10 ms
==========  ========  ========  ==================  ===================  ==========  ==============  ========

Both: condim 3 on a sphere of the wheel's radius (one contact point), elliptic
cones, implicitfast, solimp 0.9 0.95 0.001 (MuJoCo's default), 1 kg wheel.

Every parameter and its reason:

* ``timestep``: ideal 0.5 ms (stiff contact and servos); realistic 1 ms, because
  a turning disk creeps sideways by at least ``v w h`` per unit damping rate
  (below), 4 mm/s at h = 1 ms in the v = 1 m/s, w = 4 rad/s turn, 8 mm/s at 2 ms.
* ``friction``: ideal 100 (with 20, 196 m/s^2, the wheel skids where eq. S1's
  commands jump at the t_j: 9.49 cm per interval from (0, 2, 0) at eps 0.5);
  realistic 1, rubber on a floor.
* ``solref`` (normal row): ideal direct -1e6 -3000 (stiff); realistic MuJoCo's
  default 0.02 1, the softness of a tyre.  Stiffening it (0.005 1 for all rows)
  cut the creep but made the fitted closed loop fail (prediction error 31 cm).
* friction rows (``slip_decay_steps``): the creep's cause.  Friction rows are
  pure damping: MuJoCo asks them for the acceleration ``-b s`` at slip velocity
  s, while the contact Jacobian of a wheel turning at w rotates by ``w h`` in a
  step (``J qacc`` leaves out ``dJ/dt qvel``, here ``v w`` sideways).  A steady
  turn therefore needs ``b_eff s = v w`` (plus the regularizer's ``R f``), a
  sideways creep ``s = v w / b_eff``, ``b_eff = solimp[0] damping / solimp[1]``.
  MuJoCo's default (b = 105/s) creeps 41 mm/s.  Noslip iterations remove only the
  ``R f / b`` part (41 -> 38 mm/s) and impratio 10 nine tenths of it: both keep
  the damping target.  The realistic preset makes the friction rows deadbeat,
  ``b_eff = 1 / h`` (:func:`friction_damping`): a slip velocity is removed in one
  step, the creep is ``v w h``; faster (0.6 steps at 2 ms) is unstable in the
  closed loop.  The pyramidal cone has no separate friction rows (45 mm/s).
* ``condim`` 3: torsional (4) or rolling (6) friction on the one-point contact
  made it worse (21 mm/s): steering scrubs the torsional friction to its limit,
  and the elliptic cone then has no grip left sideways.
* ``kv_drive``, ``kv_steer``: ideal 20, 150; realistic 30, 20.  A stiff steering
  servo (implicitfast integrates its damping) follows w; a stiffer drive servo
  yanks the wheel where v jumps (kv 100 / 60 on the old ideal preset: 33 cm per
  interval), and kv_drive 25 or 30 raise the worst ideal prediction error from
  0.23 to 0.50 and 1.06 cm.
* commands (``control_dt``): ideal 2 ms, realistic 10 ms; limits 2 m/s, 8 rad/s
  (realistic).  The loop holds (v, w) over a period with v = u2 + across u1; the
  ideal preset takes ``across`` at the period's midpoint (``speed_lead`` 0.5): at
  its start the exact unicycle under those commands misses the held-u prediction by
  up to 1.68 cm per interval at 2 ms (from (0.5, -1.8, -3) at eps 1), whatever the
  physics.  The realistic disk (10 ms periods, clipped commands) keeps the start:
  there the midpoint made eq. S1 at eps 0.25 diverge under the clip.

Measured (mujoco 4.0.1; ``python scripts/slip_study.py --robot disk``, lateral
slip in mm/s; ``mjosc run --robot disk --preset realistic --start 1,1,0.5
--fit-limits --duration 20 --json``):

==============================  ==========  ==========  ==============  ==========
realistic disk                  limit turn  smooth      closed loop     prediction
                                (1, 4)      profile     lateral rms     error max
==============================  ==========  ==========  ==============  ==========
before (2 ms, default rows)     41.5        15.2        2.73            4.37 cm
preset (1 ms, deadbeat rows)    3.9         1.4         0.26            3.36 cm
==============================  ==========  ==========  ==============  ==========

The ideal preset between starts up to 2 m from the goal (``python
scripts/ideal_disk_study.py``, 8 starts x eps 0.5 and 1): the interval prediction
error stays <= 0.23 cm on all 16 runs (9.49 cm before, with friction 20, kv 30 / 20
and v from the pose at the period's start); the standard run's max deviation from
the twin fell at eps 0.25, 0.5 and 1 (1.95, 0.246, 2.45 -> 0.156, 0.107, 1.56 cm).
docs/robots.md has the table.

Slip still appears where friction runs out: at friction 0.3 (2.9 m/s^2) the
limit turn (4 m/s^2) slides sideways at 0.48 m/s, and a command jump skids.

Commands: ``ctrl = (v / radius, w)`` (axle rate, steering rate).
Sensors: ``axle_pos``/``axle_quat`` (framepos/framequat at the axle midpoint),
``axle_vel`` (velocimeter), ``axle_gyro``, ``axle_rate``/``axle_angle`` (axle jointvel/jointpos).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from mjosc.physics.robots.base import Robot, check_pose, set_velocity_servo


def friction_damping(timestep: float, solimp, steps: float = 1.0) -> float:
    """Direct-form damping of the friction rows that removes a slip velocity in ``steps`` physics steps.

    Friction rows are pure damping: MuJoCo asks them for the acceleration
    ``-b s`` (s the slip velocity), with ``b = damping / solimp[1]``, and the
    impedance ``solimp[0]`` passes the fraction ``solimp[0]`` of it, so one step
    of length h multiplies s by ``1 - h b solimp[0]``: ``steps = 1`` is deadbeat,
    ``steps < 0.5`` unstable.
    """
    return solimp[1] / (solimp[0] * steps * timestep)


class RollingDisk(Robot):
    """The rolling disk (radius 0.1 m, 1 kg) in its scene.

    Parameters (keyword-only)
    -------------------------
    preset: "ideal" (default) or "realistic" (see the module's table).
    timestep: override the preset's physics step (s).
    v_max, w_max: override the preset's command limits (None = unlimited).
    """

    name = "disk"
    scene_file = "rolling_disk/scene.xml"
    PRESET_TABLE = {
        "ideal": dict(timestep=5e-4, friction=100.0, solref=(-1e6, -3000.0), slip_decay_steps=None, condim=3,
                      kv_drive=20.0, kv_steer=150.0, v_max=None, w_max=None, control_dt=2e-3,
                      speed_lead=0.5),
        "realistic": dict(timestep=1e-3, friction=1.0, solref=(0.02, 1.0), slip_decay_steps=1.0, condim=3,
                          kv_drive=30.0, kv_steer=20.0, v_max=2.0, w_max=8.0, control_dt=1e-2),
    }

    def _edit_spec(self, spec: mujoco.MjSpec, params: dict) -> None:
        # The tyre-floor contact is the explicit pair of scene.xml: its parameters, not the geom's, apply.
        pair = spec.pair("tyre_floor")
        pair.condim = params["condim"]
        pair.friction[0] = pair.friction[1] = params["friction"]
        pair.solref = list(params["solref"])
        if params["slip_decay_steps"] is not None:
            pair.solreffriction = [-1.0, -friction_damping(params["timestep"], pair.solimp,
                                                            params["slip_decay_steps"])]
        set_velocity_servo(spec.actuator("drive"), params["kv_drive"], None)
        set_velocity_servo(spec.actuator("steer"), params["kv_steer"], None)

    def _bind(self, model: mujoco.MjModel) -> None:
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "wheel_contact")
        self.radius = float(model.geom_size[gid, 0])
        jid = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)
               for n in ("slide_x", "slide_y", "slide_z", "steer", "axle")}
        self._qadr = {n: int(model.jnt_qposadr[j]) for n, j in jid.items()}
        self._vadr = {n: int(model.jnt_dofadr[j]) for n, j in jid.items()}
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "axle_rate")
        self.axle_rate_adr = int(model.sensor_adr[sid])
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "axle_angle")
        self.axle_angle_adr = int(model.sensor_adr[sid])

    def travel(self, data: mujoco.MjData) -> float:
        """The axle encoder's distance: radius x axle angle (m)."""
        return self.radius * float(data.sensordata[self.axle_angle_adr])

    def _ctrl_matrix(self):
        return [[1.0 / self.radius, 0.0], [0.0, 1.0]]

    def set_pose(self, data: mujoco.MjData, pose, *, v: float = 0.0, w: float = 0.0) -> None:
        """Place the disk upright at ``pose`` rolling with (v, w) (no slip), then mj_forward."""
        x, y, theta = check_pose(pose)
        q, dq = self._qadr, self._vadr
        data.qpos[q["slide_x"]] = x
        data.qpos[q["slide_y"]] = y
        data.qpos[q["slide_z"]] = 0.0
        data.qpos[q["steer"]] = theta
        data.qvel[:] = 0.0
        data.qvel[dq["slide_x"]] = v * math.cos(theta)
        data.qvel[dq["slide_y"]] = v * math.sin(theta)
        data.qvel[dq["steer"]] = w
        data.qvel[dq["axle"]] = v / self.radius
        data.ctrl[:] = self.ctrl_for(v, w)
        mujoco.mj_forward(self.model, data)

    def slip_arrays(self, sensordata: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lateral, longitudinal) velocity of the contact point relative to the floor (m/s), per row.

        The contact point lies below the axle midpoint, on the steering axis, so
        steering does not move it: lateral slip is the midpoint's sideways
        velocity, longitudinal slip its forward velocity minus radius * axle rate.
        """
        s = np.asarray(sensordata)
        return s[:, self.vel_adr + 1], s[:, self.vel_adr] - self.radius * s[:, self.axle_rate_adr]

    def slip_from_readings(self, sensors: list) -> tuple[float, float]:
        """:meth:`slip_arrays` of one sensordata list, on floats (the same arithmetic, bit for bit)."""
        return sensors[self.vel_adr + 1], sensors[self.vel_adr] - self.radius * sensors[self.axle_rate_adr]
