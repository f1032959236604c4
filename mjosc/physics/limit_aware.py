"""The limit-aware closed loop: the robot-facing ParkingController driving a MuJoCo robot within its limits.

``run_closed_loop(..., limits="fit")`` (the default for a preset with limits)
runs :class:`mjosc.unicycle.parking.ParkingController` -- the same
``command(t, pose) -> (v, w)`` a real robot's loop calls -- once per control
period (:func:`mjosc.physics.engine.run_stepper`): the pose the robot measures
(``robot.sensing``: ground truth by default, or odometry, noise, latency), the
command through the robot's command queue (one period of latency on the
TurtleBot3 preset), then the robot's own clip.

Without eps the controller plans the transient from the start (fast parking),
then keeps steering to the goal from the measured pose at every interval end;
with eps every interval steers to (1 - gamma eps) x, lasting eps or as much
longer as the limits need.  The kinematic twin is the same design on the exact
model (:meth:`ParkingController.predict`, intervals starting on the control
periods as in the loop), so deviation, prediction error and ``predicted_time``
compare MuJoCo with the time-scaled prediction.
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

from mjosc.checks import choice, finite_vector
from mjosc.errors import MjoscError
from mjosc.physics import engine
from mjosc.physics.metrics import drive_metrics, run_metrics
from mjosc.physics.names import LIMIT_MODES
from mjosc.physics.record import RunRecord
from mjosc.unicycle.coords import brockett_position_gaps, brockett_to_pose_unchecked, pose_to_brockett_unchecked
from mjosc.physics.robots.sensing import KINDS as SENSING_KINDS
from mjosc.physics.robots.sensing import PoseSensing
from mjosc.unicycle.limits import DiffDriveLimits, choose_gamma_eps
from mjosc.unicycle.parking import ParkingController, predicted_states

__all__ = ["LIMIT_MODES", "robot_limits", "check_limits", "fit_eq_s1", "check_sensing", "make_controller",
           "run_limit_aware"]


def robot_limits(robot) -> DiffDriveLimits | None:
    """The robot's limits as :class:`DiffDriveLimits` (rim speed with track, accelerations, (v, w) box); None if none."""
    wheel, v_max, w_max = robot.wheel_speed_max, robot.v_max, robot.w_max
    if wheel is None and v_max is None and w_max is None:
        return None
    track = getattr(robot, "track", None)
    return DiffDriveLimits(wheel_speed_max=wheel, track=track, linear_acceleration_max=robot.accel_max,
                           angular_acceleration_max=robot.alpha_max, v_max=v_max, w_max=w_max)


def check_limits(limits, robot) -> str:
    """The run's limit mode: None -> "fit" for a robot with limits, "off" without; MjoscError for unknown names."""
    has_limits = robot_limits(robot) is not None
    if limits is None:
        return "fit" if has_limits else "off"
    if limits not in LIMIT_MODES:
        raise MjoscError(f"unknown limits {limits!r}; choose one of {', '.join(LIMIT_MODES)}", parameters=("limits",))
    if limits == "fit" and not has_limits:
        raise MjoscError(f"limits 'fit' needs a robot with speed bounds; the {robot.preset} {robot.name} has none: "
                         "use the realistic preset, give the robot v_max/w_max, or limits 'off'",
                         parameters=("limits",))
    return limits


def fit_eq_s1(robot, start, goal, *, eps, gamma, limits, branch) -> tuple[float, float, str]:
    """Eq. S1's (eps, gamma, limits) with the predicted peaks of |v| and |w| within the robot's limits
    (:func:`mjosc.unicycle.limits.choose_gamma_eps`); limits "clip" unless given."""
    given = [name for name, value in (("eps", eps), ("gamma", gamma)) if value is not None]
    if given:
        raise MjoscError(f"fit_limits chooses eps and gamma from the robot's limits; drop {' and '.join(given)} "
                         "or drop fit_limits", parameters=("fit_limits", "eps", "gamma"))
    if robot.v_max is None or robot.w_max is None:
        raise MjoscError(f"fit_limits needs speed limits; the {robot.preset} {robot.name} has none: use preset "
                         "realistic", parameters=("fit_limits", "preset"))
    try:
        choice = choose_gamma_eps(start, goal, v_max=robot.v_max, w_max=robot.w_max, branch=branch or "min")
    except MjoscError as exc:
        reason = getattr(exc, "reason", str(exc))  # no eps fits: the reason without choose_gamma_eps's fix
        raise MjoscError(f"fit_limits: {reason}; give a start closer to goal, or eps and gamma yourself "
                         "(without fit_limits)", parameters=("fit_limits", "start", "goal", "eps", "gamma")) from None
    return choice.eps, choice.gamma, limits or "clip"


def check_sensing(robot, sensing: str, pose_noise, limits: str):
    """The robot with the pose sensing a limit-aware run sees (a copy when it changes), or the robot itself."""
    choice(sensing, SENSING_KINDS, "sensing")
    noise = finite_vector(pose_noise, 2, "pose_noise", what="position m, heading rad")
    if sensing == "ground_truth" and not noise.any():
        return robot
    if limits != "fit":
        raise MjoscError("sensing and pose_noise apply to the limit-aware loop (limits fit) only",
                         parameters=("sensing", "pose_noise", "limits"))
    if noise.min() < 0:
        raise MjoscError(f"pose_noise must be two non-negative numbers, got {noise.tolist()}",
                         parameters=("pose_noise",))
    robot = copy.copy(robot)  # the caller's robot keeps its own sensing
    robot.sensing = PoseSensing(kind=sensing, noise_position=float(noise[0]), noise_heading=float(noise[1]))
    return robot


def make_controller(robot, goal, *, eps, gamma, options: dict | None = None) -> ParkingController:
    """The ParkingController of a run: the robot's limits, the goal, base eps (None: planned) and gamma.

    ``options``: more keyword options of :class:`ParkingController` (margin, hold_eps, plan_options, window).
    """
    options = dict(options or {})
    for name in ("eps", "gamma", "goal", "limits"):
        if name in options:
            raise MjoscError(f"controller_options must not set {name!r}: it is a run option")
    return ParkingController(goal, robot_limits(robot), eps=eps, gamma=gamma, **options)


def run_limit_aware(robot, model, data, spec: engine.RunSpec, controller: ParkingController, kernel, *,
                    messages: list, progress=None) -> RunRecord:
    """Place the robot at rest at the start, run the controller once per control period, record.

    ``controller``: a fresh one (:func:`make_controller`; a used one needs ``controller.reset()`` first);
    ``kernel``: the run's :class:`mjosc.physics.control.Kernel` (sensing the true pose for the record);
    ``messages``: MuJoCo's warning texts, collected by the caller.
    """
    mujoco.mj_resetData(model, data)
    robot.set_pose(data, spec.start, v=0.0, w=0.0)
    mujoco.mj_forward(model, data)
    robot.reset_sensing(data, 0.0)
    queue = robot.command_queue()
    queue.reset(0.0, 0.0)
    log, periods = engine.run_stepper(robot, model, data, spec, controller, queue, kernel, progress=progress)
    return _record(robot, spec, controller, log, periods, messages)


def _record(robot, spec, controller, log, periods, messages) -> RunRecord:
    timing = spec.timing
    t = log.record_step * timing.dt
    pose = log.record_pose
    finite = bool(np.all(np.isfinite(log.final_pose)))
    # the kinematic side first: the twin, each interval's target against the state measured at its end
    x0 = (controller.interval_states[0] if controller.interval_states
          else pose_to_brockett_unchecked(spec.start, spec.goal))
    intervals = controller.predict(x0, float(t[-1]) + timing.dt, period=timing.period_steps * timing.dt)
    twin_brockett = predicted_states(intervals, t)
    twin_pose = brockett_to_pose_unchecked(twin_brockett, spec.goal)
    completed = len(controller.interval_states) - 1
    errors = brockett_position_gaps(np.array(controller.interval_targets[:completed], float).reshape(-1, 3),
                                    np.array(controller.interval_states[1:], float).reshape(-1, 3)) \
        if finite and completed >= 1 else np.zeros(0)
    brockett_states = pose_to_brockett_unchecked(pose, spec.goal) if finite else np.full_like(pose, np.nan)
    _, segment_lengths, _, _ = engine.stepper_cuts(timing)
    drive = drive_metrics(t=t, pose=pose, twin_pose=twin_pose, goal=spec.goal, command_t=periods.period_t,
                          command_v=periods.period_v, command_w=periods.period_w,
                          period=timing.period_steps * timing.dt, track=getattr(robot, "track", None),
                          interval_lengths=controller.interval_lengths, tol_position=spec.tol_position,
                          tol_heading=spec.tol_heading)
    metrics = run_metrics(
        final_pose=log.final_pose, goal=spec.goal, final_x=log.final_x, pose=pose, twin_pose=twin_pose,
        prediction_errors=errors, lateral=log.lateral, longitudinal=log.longitudinal,
        seg_steps=segment_lengths[:len(log.u1)], saturated=log.saturated, warnings=log.warnings,
        failed=log.failure is not None, tol_position=spec.tol_position, tol_heading=spec.tol_heading, drive=drive)
    eps = controller.eps if controller.eps is not None else (
        controller.interval_lengths[0] if controller.interval_lengths else math.nan)
    return RunRecord(
        robot=robot, preset=robot.preset, eps=eps, mode="sampled", gamma=controller.gamma, start=spec.start,
        goal=spec.goal, t=t, qpos=log.record_qpos, pose=pose, twin_pose=twin_pose, brockett=brockett_states,
        twin_brockett=twin_brockett, command=log.record_command, applied=log.record_applied, metrics=metrics,
        branch="min", interval_prediction_error=errors, failure=log.failure, warning_messages=list(messages),
        stepping="period", limits="fit", interval_lengths=list(controller.interval_lengths), controller=controller)
