"""The smooth polar-coordinate pose controller (Astolfi / Siegwart / Corke type)."""

from __future__ import annotations

import math

import numpy as np

from mjosc.controllers.base import Controller, goal_frame_pose, normalize
from mjosc.unicycle.coords import wrap_angle
from mjosc.errors import MjoscError


#: PythonRobotics' gains, and the gains for a robot with a rim-speed limit (see the class docstring).
DEFAULT_GAINS = {"k_rho": 9.0, "k_alpha": 15.0, "k_beta": -3.0}
LIMITED_GAINS = {"k_rho": 0.3, "k_alpha": 2.0, "k_beta": -1.0}
RIM_MARGIN = 1.0 - 1e-6  # the action is float32: stay clear of its rounding


def _checked_gains(gains: dict, robot: str = "") -> tuple:
    """(k_rho, k_alpha, k_beta) as floats if they meet the stability conditions; ``robot`` names the robot
    kind whose defaults filled in the gains not given."""
    k_rho, k_alpha, k_beta = float(gains["k_rho"]), float(gains["k_alpha"]), float(gains["k_beta"])
    if not (k_rho > 0 and k_beta < 0 and k_alpha > k_rho):
        where = f" on {robot} (its defaults fill in the gains not given)" if robot else ""
        raise MjoscError(
            f"polar gains need k_rho > 0, k_beta < 0, k_alpha > k_rho; got "
            f"k_rho={k_rho}, k_alpha={k_alpha}, k_beta={k_beta}{where}"
        )
    return k_rho, k_alpha, k_beta


class PolarController(Controller):
    """Move-to-pose feedback in polar coordinates.

    Sources: A. Astolfi, "Exponential stabilization of a wheeled mobile robot via
    discontinuous control", J. Dyn. Sys. Meas. Control 121 (1999); R. Siegwart and
    I. Nourbakhsh, "Introduction to Autonomous Mobile Robots", MIT Press 2004, sec. 3.6.2.4;
    P. Corke, "Robotics, Vision and Control", Springer 2017, sec. 4.1.1.4 -- the law
    PythonRobotics' ``move_to_pose`` implements.  With the goal at the origin of the
    goal frame and the robot at (x, y, th):

        rho = sqrt(x^2 + y^2),  alpha = wrap(atan2(-y, -x) - th),  beta = wrap(-th - alpha)
        v = k_rho rho,  w = k_alpha alpha + k_beta beta

    When the goal lies behind at the start (|alpha| > pi/2), the robot drives
    backwards for the whole episode: the same law with the rear as the front
    (th -> th + pi, final heading pi, v -> -v).  Siegwart and Nourbakhsh show that
    alpha then never leaves its half-plane; flipping the direction at every step
    instead (PythonRobotics' shortcut) chatters or diverges under saturation.
    Locally exponentially stable in polar coordinates for k_rho > 0, k_beta < 0,
    k_alpha > k_rho; the map to polar coordinates is singular at rho = 0 (it is
    discontinuous in the pose, which is how it escapes Brockett's obstruction).

    Gains (PythonRobotics' defaults): k_rho = 9, k_alpha = 15, k_beta = -3.  A
    command beyond the limits is scaled down as a whole (same curvature v / w),
    so this controller never saturates; it slows down instead -- against the
    action box and, on a robot with a wheel rim-speed limit (``info["drive_limits"]``),
    against |v| + (track / 2) |w| <= wheel_speed_max too, which the robot would
    otherwise enforce wheel by wheel, bending the arc.

    On such a robot (``mjosc/DiffDrive-v0`` realistic) the gains default to
    ``LIMITED_GAINS`` = (k_rho 0.3, k_alpha 2, k_beta -1) unless given: with the
    default gains the distance contracts at rate k_rho = 9 /s while the angles
    (alpha, beta) contract at 3 /s (linearization: lambda^2 + (k_alpha - k_rho) lambda
    - k_beta k_rho = 0), and scaling the command down keeps the path, so the robot
    reaches sub-millimetre distances with its heading still off; there the bearing
    beta is set by millimetre-scale contact creep and latency and the heading stalls
    (docs/compare/README.md, "Why polar failed").  The limit-suited gains keep
    k_rho rho near 0.22 m/s at 0.7 m and satisfy Siegwart's strong-stability
    condition k_alpha + 5/3 k_beta - 2/pi k_rho > 0.
    """

    name = "polar"

    def __init__(self, *, k_rho: float | None = None, k_alpha: float | None = None, k_beta: float | None = None):
        given = {name: value for name, value in (("k_rho", k_rho), ("k_alpha", k_alpha), ("k_beta", k_beta))
                 if value is not None}
        for robot, defaults in (("a robot without drive limits", DEFAULT_GAINS),
                                ("a robot with drive limits", LIMITED_GAINS)):
            _checked_gains({**defaults, **given}, robot)  # reset picks one set: both must hold, here
        self._given = given
        self._set_gains({**DEFAULT_GAINS, **given})
        self._backward: bool | None = None
        self._wheel = None  # (track / 2, wheel_speed_max) on a robot with a rim limit

    def _set_gains(self, gains: dict) -> None:
        self.k_rho, self.k_alpha, self.k_beta = _checked_gains(gains)

    def _angles(self, obs, backward: bool):
        x, y, th = goal_frame_pose(obs)
        if backward:
            th = th + math.pi  # the rear is the "front"; it must end pointing at pi
        rho = math.hypot(x, y)
        alpha = wrap_angle(math.atan2(-y, -x) - th)
        beta = wrap_angle((math.pi if backward else 0.0) - th - alpha)
        return rho, alpha, beta

    def reset(self, obs, info) -> None:
        _, alpha, _ = self._angles(obs, backward=False)
        self._backward = abs(alpha) > math.pi / 2
        limits = info.get("drive_limits")
        self._wheel = None if not limits else (0.5 * limits["track"], limits["wheel_speed_max"])
        self._set_gains({**(LIMITED_GAINS if limits else DEFAULT_GAINS), **self._given})

    def act(self, obs, info):
        if self._backward is None:
            self.reset(obs, info)
        rho, alpha, beta = self._angles(obs, self._backward)
        v = self.k_rho * rho * (-1.0 if self._backward else 1.0)
        w = self.k_alpha * alpha + self.k_beta * beta
        action = normalize(v, w, info)
        # Slow down along the same arc rather than clip v and w separately:
        # clipping w alone at high gains makes this law circle for ever.
        scale = max(1.0, float(np.abs(action).max()))
        if self._wheel is not None:  # and within the rim limit (a hair inside: the robot clips exactly)
            half_track, rim = self._wheel
            scale = max(scale, (abs(v) + half_track * abs(w)) / (RIM_MARGIN * rim))
        return action / scale

    @property
    def params(self) -> dict:
        return {"k_rho": self.k_rho, "k_alpha": self.k_alpha, "k_beta": self.k_beta}
