"""This paper's feedback (Zuyev, eq. S1 with the Brockett closed form) through the exact unicycle map."""

from __future__ import annotations

import math

from mjosc.unicycle import coords
from mjosc.controllers.base import Controller, brockett_state, goal_frame_pose, info_time, normalize
from mjosc.controllers.car import CarOscillatingLaw
from mjosc.errors import MjoscError
from mjosc.theory.feedback import DEFAULT_BRANCH, OscillatingFeedback, check_mode
from mjosc.theory.lyapunov import scaled
from mjosc.theory.systems import brockett
from mjosc.checks import choice, positive_number, whole_number
from mjosc.theory.limits import check_margin
from mjosc.unicycle.limits import DiffDriveLimits
from mjosc.unicycle.parking import ParkingController

#: How the law meets a robot's limits: plan within them (ParkingController) or clip eq. S1.
LIMIT_MODES = ("plan", "clip")


class LimitedParking:
    """The env-side wrapper of :class:`ParkingController`: goal frame, latency, re-planning."""

    def __init__(self, limits: DiffDriveLimits, margin: float, replan_distance: float, plan_options: dict):
        self.controller = ParkingController((0.0, 0.0, 0.0), limits, margin=margin, plan_options=plan_options)
        self.replan_distance = replan_distance

    def act(self, obs, info):
        t, dt = info_time(info)
        # the command acts latency_periods steps from now, for one step: evaluate at that step's middle
        t_command = t + (int(info.get("latency_periods", 0)) + 0.5) * dt
        pose = goal_frame_pose(obs)  # the goal frame: the controller's goal is the origin
        controller = self.controller
        if controller.plan_finished(t_command) and math.hypot(pose[0], pose[1]) > self.replan_distance:
            controller.reset()  # the plan ended far from the goal: plan again from here
        v, w = controller.command(t_command, pose)
        return normalize(v, w, info)


class OscillatingController(Controller):
    """Zuyev's oscillating feedback on the Brockett coordinates of the unicycle.

    Source: A. Zuyev, "Exponential stabilization of nonholonomic systems by means
    of oscillating controls", section ``section_Brockett``:
    u1 = v1 + a cos(2 pi k t / eps), u2 = v2 + a sin(2 pi k t / eps) with
    v = -gamma (x1, x2), k = sign x3 and a = -gamma x1 +/- sqrt(gamma^2 x1^2 + 2 pi gamma |x3| / eps)
    (V = gamma |x|^2 / 2), then (v, w) = (u2 + (x sin th - y cos th) u1, u1)
    (:mod:`mjosc.unicycle.coords`).  The phase t is the environment's time, so the sampling
    instants t_j = j eps line up with the observation's phase.

    Gains: ``eps`` (default: the environment's ``info["eps"]``, 1 s for the
    mjosc envs), ``gamma`` = 1 (so one exact sampled interval maps x to
    (1 - gamma eps) x), ``mode`` = "sampled" (gains frozen at t_j; "classical"
    recomputes them every step), ``branch`` = the feedback's default ("min" sampled,
    "+" classical).

    The environment holds (v, w) constant over a step, so the law is evaluated
    at the middle of the step (midpoint rule, error O(dt^2) per step).

    On ``mjosc/Car-v0`` (``info["system"] == "kinematic_car"``) it is the degree-2
    extension instead (:class:`mjosc.controllers.car.CarOscillatingLaw`, sampled mode;
    gamma default the env's, 0.5 / eps).

    On a robot with limits (``info["drive_limits"]``, e.g. ``mjosc/DiffDrive-v0``
    realistic) it is the limit-aware design (``limits="plan"``, the default there):
    :class:`mjosc.unicycle.parking.ParkingController` plans the transient from the
    first observed pose within the wheel rim speed and the accelerations
    (``margin`` 0.95 of each), steers from the *measured* pose to the plan's next
    waypoint at every interval start, and after the plan keeps steering to the goal;
    it re-plans from the measured pose when the plan has ended and the position
    error exceeds ``replan_distance`` (default 0.05 m).  The command reaches the
    wheels ``info["latency_periods"]`` steps late, so the law is evaluated at the
    middle of the step in which it acts.  ``limits="clip"`` keeps eq. S1 at the
    env's eps, clipped by the robot.  Planning options: ``plan_intervals`` (2) --
    the number of intervals of the plan (see :func:`mjosc.unicycle.parking.plan_parking`).
    """

    name = "oscillating"

    def __init__(self, *, eps: float | None = None, gamma: float | None = None, mode: str = "sampled",
                 branch: str | None = None, limits: str = "plan", margin: float = 0.95,
                 replan_distance: float = 0.05, plan_intervals: int = 2):
        self.eps = None if eps is None else float(eps)
        self._gamma_given = gamma is not None
        self.gamma = 1.0 if gamma is None else float(gamma)
        self.mode = check_mode(mode)
        self.branch = branch
        self.V = scaled(self.gamma)  # validates gamma
        self._feedback: OscillatingFeedback | None = None
        self._car = None
        self.limits = choice(limits, LIMIT_MODES, "limits")
        self.margin = check_margin(margin)
        self.replan_distance = positive_number(replan_distance, "replan_distance")
        self.plan_intervals = whole_number(plan_intervals, "plan_intervals", minimum=1)
        self._parking: LimitedParking | None = None

    def reset(self, obs, info) -> None:
        eps = self.eps if self.eps is not None else info.get("eps")
        if eps is None:
            raise MjoscError("the oscillating controller needs eps: pass eps=... or use an mjosc environment")
        self._car = None
        self._parking = None
        if info.get("drive_limits") and self.limits == "plan":
            self._parking = LimitedParking(DiffDriveLimits(**info["drive_limits"]), self.margin,
                                           self.replan_distance, {"intervals": (self.plan_intervals,)})
            self._feedback = None
            return
        if info.get("system") == "kinematic_car":  # mjosc/Car-v0: the degree-2 design
            if self.mode != "sampled":
                raise MjoscError("the car's degree-2 oscillating law runs in sampled mode only; drop mode=classical")
            gamma = self.gamma if self._gamma_given else info.get("gamma")
            self._car = CarOscillatingLaw(eps, gamma, self.branch, info["wheelbase"])
            self._feedback = self._car.feedback
            return
        self._feedback = OscillatingFeedback(brockett(), eps, V=self.V, mode=self.mode, branch=self.branch)
        self._feedback.reset()

    def act(self, obs, info):
        if self._feedback is None and self._parking is None:
            self.reset(obs, info)
        if self._parking is not None:
            return self._parking.act(obs, info)
        if self._car is not None:
            return self._car.act(obs, info)
        t, dt = info_time(info)
        u1, u2 = self._feedback.control(t + 0.5 * dt, brockett_state(obs))
        v, w = coords.brockett_to_unicycle_input(goal_frame_pose(obs), u1, u2)
        return normalize(float(v), float(w), info)

    @property
    def params(self) -> dict:
        if self._parking is not None:
            return {"design": "limit-aware plan (ParkingController)", "margin": self.margin,
                    "replan_distance": self.replan_distance, "plan_intervals": self.plan_intervals}
        fb = self._feedback
        eps = fb.eps if fb else (self.eps if self.eps is not None else "the env's eps")
        gamma = fb.V.name if self._car is not None else self.gamma
        return {"eps": eps, "gamma": gamma, "mode": self.mode,
                "branch": fb.branch if fb else (self.branch or DEFAULT_BRANCH[self.mode])}
