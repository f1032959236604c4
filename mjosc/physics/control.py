"""One control period's computation: sensors -> pose -> goal frame -> Brockett -> u -> (v, w) -> ctrl.

Written once for one robot and for N robots: the functions use arithmetic and
the math functions of a :class:`Kernel` only, so one robot runs them on Python
floats with ``math.sin`` (the cheapest a Python loop gets) and a batch on (N,)
arrays with ``numpy.sin``.  Sensor readings come as ``sensors[i]``: a list (one
robot's sensordata row) or the transposed batch sensordata (nsensordata, N);
commands go to ``ctrl[k]``: one robot's ``data.ctrl`` or the transposed batch
ctrl (nu, N).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from mjosc.theory.brockett import brockett_gains_unchecked
from mjosc.theory.feedback import control_from_gains
from mjosc.unicycle.coords import continue_heading, goal_frame_parts, yaw_from_quaternion

__all__ = ["Kernel", "SCALAR_MATH", "ARRAY_MATH", "sense", "pose_parts", "command", "write_ctrl", "brockett_state",
           "sampled_controls", "classical_controls"]


def _clip_scalar(value, low, high):
    return low if value < low else (high if value > high else value)


def _clip_array(value, low, high):
    return np.minimum(np.maximum(value, low), high)


#: (sin, cos, atan2, clamp) for Python floats and for numpy arrays.
SCALAR_MATH = (math.sin, math.cos, math.atan2, _clip_scalar)
ARRAY_MATH = (np.sin, np.cos, np.arctan2, _clip_array)


@dataclass(frozen=True)
class Kernel:
    """What a control period needs besides the state: sensor addresses, goal, limits, actuator map, math.

    goal_x, goal_y, goal_heading, v_max, w_max are floats (one robot) or (N,) arrays.
    ctrl_rows: ((ctrl_k per v, ctrl_k per w) for each actuator k).
    """

    pos_adr: int
    quat_adr: int
    goal_x: object
    goal_y: object
    goal_heading: object
    cos_goal: object
    sin_goal: object
    v_max: object
    w_max: object
    ctrl_rows: tuple
    sin: Callable
    cos: Callable
    atan2: Callable
    clamp: Callable


def make_kernel(robot, goal, v_max, w_max, math_functions) -> Kernel:
    """The kernel of ``robot`` for goal (3,) or (3, N) and limits (inf = none)."""
    gx, gy, gth = goal
    return Kernel(pos_adr=robot.pos_adr, quat_adr=robot.quat_adr, goal_x=gx, goal_y=gy, goal_heading=gth,
                  cos_goal=math_functions[1](gth), sin_goal=math_functions[0](gth), v_max=v_max, w_max=w_max,
                  ctrl_rows=tuple(tuple(float(c) for c in row) for row in np.asarray(robot.ctrl_matrix)),
                  sin=math_functions[0], cos=math_functions[1], atan2=math_functions[2], clamp=math_functions[3])


def sense(sensors, heading, k: Kernel):
    """Sensors -> (x, y, heading, along, across): the world position, the goal-frame heading
    continued from ``heading`` (no 2 pi jumps) and the Brockett map's along / across parts."""
    p, q = k.pos_adr, k.quat_adr
    px, py = sensors[p], sensors[p + 1]
    yaw = yaw_from_quaternion(sensors[q], sensors[q + 1], sensors[q + 2], sensors[q + 3], k.atan2)
    heading = continue_heading(heading, yaw - k.goal_heading)
    along, across = goal_frame_parts(px, py, heading, k.goal_x, k.goal_y, k.cos_goal, k.sin_goal, k.sin, k.cos)
    return px, py, heading, along, across


def pose_parts(px, py, heading, k: Kernel):
    """World position and goal-frame heading -> (along, across) of the Brockett map."""
    return goal_frame_parts(px, py, heading, k.goal_x, k.goal_y, k.cos_goal, k.sin_goal, k.sin, k.cos)


def brockett_state(heading, along, across):
    """(x1, x2, x3) of the Brockett integrator from the parts :func:`sense` returns."""
    return heading, along, 2.0 * across - heading * along


def command(u1, u2, along, across, lead, k: Kernel):
    """Brockett inputs held over a segment -> the commanded forward speed v and the applied (clipped) (v, w).

    v = u2 + across u1 with ``across`` taken ``lead`` seconds into the segment, as the held inputs
    move it (across' = u1 along, along' = u2).  At the segment's midpoint (the robot's
    ``speed_lead`` 0.5) v is, like u, a midpoint value and the held (v, w) follow the held-u
    prediction to second order; at its start (0) the exact unicycle misses the prediction by up
    to 1.7 cm per interval with 2 ms periods.
    """
    v = u2 + (across + u1 * lead * (along + 0.5 * lead * u2)) * u1
    return v, k.clamp(v, -k.v_max, k.v_max), k.clamp(u1, -k.w_max, k.w_max)


def write_ctrl(ctrl, v_applied, w_applied, k: Kernel) -> None:
    """ctrl = ctrl_matrix @ (v, w), actuator by actuator."""
    for index, (per_v, per_w) in enumerate(k.ctrl_rows):
        ctrl[index] = per_v * v_applied + per_w * w_applied


def sampled_controls(feedback, x, t_mid):
    """Brockett inputs at the segments' midpoint offsets t_mid (T,) under the gains frozen at x:
    x (3,) -> (u1 (T,), u2 (T,)); x (B, 3) -> (u1 (B, T), u2 (B, T))."""
    gains = brockett_gains_unchecked(x, feedback.eps, feedback.branch, feedback.V)
    if gains.v.ndim == 1:  # one state: eq. S1's one pair (u1, u2) = v + a (cos, sin), as control_from_gains
        (v1, v2), a = gains.v.tolist(), float(gains.a[0])  # forms it, without its general broadcasting
        phase = 2 * np.pi * float(gains.k[0]) * t_mid / feedback.eps
        return v1 + a * np.cos(phase), v2 + a * np.sin(phase)
    u = control_from_gains(t_mid, gains, feedback.eps, 2)
    return u[..., 0], u[..., 1]


def classical_controls(feedback, heading, along, across, t_mid):
    """Brockett inputs at offset t_mid with the gains re-evaluated at the measured state
    (floats -> floats, (B,) arrays -> (B,) arrays)."""
    x = np.stack(np.broadcast_arrays(*brockett_state(heading, along, across)), axis=-1)
    gains = brockett_gains_unchecked(x, feedback.eps, feedback.branch, feedback.V)
    u = control_from_gains(t_mid, gains, feedback.eps, 2)
    if u.ndim == 1:
        return float(u[0]), float(u[1])
    return u[..., 0], u[..., 1]
