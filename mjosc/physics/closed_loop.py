"""Closed loops on MuJoCo robots, measured against the ideal kinematic twin: one run or N at once.

One control period is: sensors -> pose -> goal frame -> Brockett coordinates ->
gains (frozen at the sampling instant in sampled mode, re-evaluated in
classical mode) -> u(t) -> (v, w) -> clipped actuator commands -> MuJoCo steps
for the period (see :mod:`mjosc.physics.timing` for the time plan and
:mod:`mjosc.physics.engine` for the loops).

* :func:`run_closed_loop`: one robot, a :class:`RunRecord`; on a robot with
  limits the limit-aware design by default (``limits="fit"``,
  :mod:`mjosc.physics.limit_aware`), eq. S1 at the literal eps otherwise;
* :func:`run_closed_loops`: N robots of one kind, each with its own start, goal,
  eps, gamma, mode and model parameters, stepped together in
  ``mujoco.batch.Batch`` threads; a list of N records, each equal (to 1e-9) to
  the single run of the same parameters and limits (eq. S1: "clip" or "off").
"""

from __future__ import annotations

import copy
import math
import sys

import mujoco
import numpy as np

from mjosc.checks import choice, positive_number
from mjosc.checks import pose as check_pose
from mjosc.errors import MjoscError
from mjosc.physics import engine
from mjosc.physics.control import ARRAY_MATH, SCALAR_MATH, make_kernel
from mjosc.physics.limit_aware import (LIMIT_MODES, check_limits, check_sensing, fit_eq_s1, make_controller,
                                       run_limit_aware)
from mjosc.physics.metrics import METRIC_KEYS, drive_metrics, run_metrics
from mjosc.physics.names import STEPPINGS
from mjosc.physics.record import RunRecord
from mjosc.physics.robots import ROBOTS, Robot, make_robot
from mjosc.physics.robots.base import MODEL_PARAMS, apply_model_params
from mjosc.physics.stepping import check_representable, mujoco_warnings_to
from mjosc.physics.timing import plan_timing, segment_plan
from mjosc.physics.twin import interval_prediction_errors, make_feedback, twin_path
from mjosc.theory.feedback import check_mode, control_from_gains
from mjosc.unicycle.coords import (from_goal_frame_unchecked, pose_to_brockett_unchecked, to_goal_frame_unchecked,
                                   wrap_angle)

__all__ = ["RunRecord", "run_closed_loop", "run_closed_loops", "METRIC_KEYS", "STEPPINGS", "MODEL_PARAMS",
           "LIMIT_MODES"]


def _robot(robot_or_name, preset, robot_options) -> Robot:
    if robot_or_name == "car" or getattr(robot_or_name, "name", None) == "car":
        raise MjoscError("the car needs degree-2 brackets: run it with mjosc.physics.car_loop.run_car_loop "
                         "(this engine drives unicycle robots through Brockett coordinates)")
    if isinstance(robot_or_name, Robot):
        return robot_or_name
    if isinstance(robot_or_name, str):
        return make_robot(robot_or_name, preset=preset, **(robot_options or {}))
    raise MjoscError(f"robot must be a name ({', '.join(ROBOTS)}) or a robot object, got {robot_or_name!r}")


def _check_model_params(params) -> dict:
    params = dict(params or {})
    for name in params:
        if name not in MODEL_PARAMS:
            raise MjoscError(f"unknown model parameter {name!r}; choose from {', '.join(MODEL_PARAMS)}")
        params[name] = positive_number(params[name], name)
    return params


def _spec(robot, *, start, goal, eps, duration, mode, gamma, branch, record_hz, control_dt, tol_position,
          tol_heading, model_params, stepping, limits="clip") -> engine.RunSpec:
    """Check one run's options (MjoscError naming the value) and plan it.

    With limits "fit" eps may be None and the time plan's "interval" is one control
    period (the controller starts its own intervals); there is no feedback or segment plan.
    """
    fit = limits == "fit"
    if eps is None and not fit:
        raise MjoscError(f"eps is required with limits {limits} (eq. S1 at the literal interval); fit_limits "
                         "chooses it from the robot's speed bounds, and limits fit plans without it on a robot "
                         "with speed bounds",
                         parameters=("eps", "limits", "fit_limits"))
    eps = None if eps is None else positive_number(eps, "eps")
    choice(stepping, STEPPINGS, "stepping")
    mode = check_mode(mode)
    if stepping == "interval" and (mode != "sampled" or fit):
        raise MjoscError("stepping interval needs eq. S1 with mode sampled and limits clip or off: classical "
                         "gains and the limit-aware design follow the measured state",
                         parameters=("stepping", "mode", "limits"))
    if fit and mode != "sampled":
        raise MjoscError("the limit-aware design (limits fit) is sampled: drop mode classical or use limits clip",
                         parameters=("mode", "limits"))
    start, goal = check_pose(start, "start"), check_pose(goal, "goal")
    check_representable(start, "start")
    check_representable(goal, "goal")
    control_dt = robot.control_dt if control_dt is None else positive_number(control_dt, "control_dt")
    period = max(1, round(control_dt / robot.timestep)) * robot.timestep
    timing = plan_timing(robot.timestep, period if fit else eps,  # eps is given unless fit
                         positive_number(duration, "duration"), control_dt, positive_number(record_hz, "record_hz"))
    start_goal = to_goal_frame_unchecked(start, goal)
    start_goal[2] = wrap_angle(start_goal[2])  # wrapped once relative to the goal, then followed continuously
    return engine.RunSpec(
        start=from_goal_frame_unchecked(start_goal, goal), goal=np.asarray(goal, float), heading0=float(start_goal[2]),
        feedback=None if fit else make_feedback(eps, positive_number(1.0 if gamma is None else gamma, "gamma"),
                                                 mode, branch), timing=timing,
        plan=None if fit else segment_plan(timing), tol_position=positive_number(tol_position, "tol_position"),
        tol_heading=positive_number(tol_heading, "tol_heading"), model_params=_check_model_params(model_params),
        stepping=stepping, limits=limits)


def _start_command(spec: engine.RunSpec) -> tuple[float, float]:
    """Eq. S1's command (v, w) at t = 0 from the start, before the clip."""
    feedback = spec.feedback
    start_goal = to_goal_frame_unchecked(spec.start, spec.goal)
    x0 = pose_to_brockett_unchecked(spec.start, spec.goal)
    u0 = control_from_gains(0.0, feedback.gains(x0), feedback.eps, 2)
    across = start_goal[0] * math.sin(start_goal[2]) - start_goal[1] * math.cos(start_goal[2])
    return u0[1] + across * u0[0], u0[0]


def _place(robot, model, data, spec: engine.RunSpec) -> None:
    """Put the robot at the start, rolling with the t = 0 command (clipped)."""
    v0, w0, _ = robot.clip_command(*_start_command(spec))
    mujoco.mj_resetData(model, data)
    robot.set_pose(data, spec.start, v=float(v0), w=float(w0))


def _limits(robot, limits: str = "clip"):
    """The controller's clip box: the robot's (v, w) limits, none (inf) for limits "off"."""
    if limits == "off":
        return math.inf, math.inf
    return (math.inf if robot.v_max is None else robot.v_max), (math.inf if robot.w_max is None else robot.w_max)


def _s1_drive(robot, spec: engine.RunSpec, log: engine.RobotLog, t, twin_pose) -> dict:
    """:func:`drive_metrics` of an eq. S1 run: the commands at the segments' midpoints, the intervals run.

    The robot starts rolling with the t = 0 command (:func:`_place`): the commands' first
    difference is from it (before the clip, as the commands are), not from rest."""
    plan, dt = spec.plan, spec.timing.dt
    ran = len(log.u1)
    return drive_metrics(t=t, pose=log.record_pose, twin_pose=twin_pose, goal=spec.goal,
                         command_t=(plan.start[:ran] + 0.5 * plan.length[:ran]) * dt, command_v=log.v,
                         command_w=log.u1, period=spec.timing.period_steps * dt, track=getattr(robot, "track", None),
                         interval_lengths=plan.interval_lengths(ran, dt), tol_position=spec.tol_position,
                         tol_heading=spec.tol_heading, initial=_start_command(spec))


def _record(robot, spec: engine.RunSpec, log: engine.RobotLog, messages: list, twin=None) -> RunRecord:
    """The run's record and metrics from what the loop measured (``twin``: its twin path at the
    record times, when a batch computed it for a feedback group)."""
    feedback, dt = spec.feedback, spec.timing.dt
    t = log.record_step * dt
    pose = log.record_pose
    finite = bool(np.all(np.isfinite(log.final_pose)))
    brockett_states = pose_to_brockett_unchecked(pose, spec.goal) if finite else np.full_like(pose, np.nan)
    if twin is None:
        twin = twin_path(feedback, pose_to_brockett_unchecked(spec.start, spec.goal), t, spec.goal, dt)
    twin_brockett, twin_pose = twin
    h = spec.plan.length[:len(log.u1)] * dt
    errors = interval_prediction_errors(log.interval_x, spec.plan.interval_first, log.u1, log.u2, h, feedback.eps,
                                        dt, completed=len(log.interval_x) - 1) if finite else np.zeros(0)
    metrics = run_metrics(
        final_pose=log.final_pose, goal=spec.goal, final_x=log.final_x, pose=pose, twin_pose=twin_pose,
        prediction_errors=errors, lateral=log.lateral, longitudinal=log.longitudinal,
        seg_steps=spec.plan.length[:len(log.u1)], saturated=log.saturated, warnings=log.warnings,
        failed=log.failure is not None, tol_position=spec.tol_position, tol_heading=spec.tol_heading,
        drive=_s1_drive(robot, spec, log, t, twin_pose))
    return RunRecord(
        robot=robot, preset=robot.preset, eps=feedback.eps, mode=feedback.mode, gamma=feedback.gamma,
        start=spec.start, goal=spec.goal, t=t, qpos=log.record_qpos, pose=pose, twin_pose=twin_pose,
        brockett=brockett_states, twin_brockett=twin_brockett, command=log.record_command,
        applied=log.record_applied, metrics=metrics, branch=feedback.branch, interval_prediction_error=errors,
        failure=log.failure, warning_messages=list(messages),
        stepping=spec.stepping, limits=spec.limits, interval_lengths=metrics["interval_lengths"])


def run_closed_loop(
    robot_or_name,
    *,
    preset: str = "ideal",
    start,
    goal=(0.0, 0.0, 0.0),
    eps: float | None = None,
    duration: float,
    mode: str = "sampled",
    gamma: float | None = None,
    branch: str | None = None,
    record_hz: float = 100.0,
    progress: bool = False,
    control_dt: float | None = None,
    tol_position: float = 0.01,
    tol_heading: float = 0.02,
    robot_options: dict | None = None,
    stepping: str = "period",
    model_params: dict | None = None,
    limits: str | None = None,
    controller_options: dict | None = None,
    fit_limits: bool = False,
    sensing: str = "ground_truth",
    pose_noise=(0.0, 0.0),
) -> RunRecord:
    """Run the oscillating feedback on a MuJoCo robot and its kinematic twin.

    Parameters
    ----------
    robot_or_name: a robot object (its own preset is used) or a name in ``mjosc.physics.robots.ROBOTS``.
    preset: "ideal" (default) or "realistic", when a name is given.
    start, goal: world poses (x, y, theta); the start heading is wrapped into
        (-pi, pi] relative to the goal once, then followed continuously.
    eps: sampling interval (s).  With limits "clip" or "off" eq. S1's literal
        interval, a whole number of physics steps (required).  With limits "fit"
        the base interval: each interval lasts eps, or as much longer as the limits
        need (``interval_lengths`` in the metrics); None (default) plans the
        transient from the start (:func:`mjosc.unicycle.parking.plan_parking`).
    duration: simulated time (s).
    mode: "sampled" (gains frozen at t_j = j eps, default) or "classical"
        (re-evaluated at the measured state every control period; eq. S1 only).
    gamma: Lyapunov scale, V = gamma |x|^2 / 2; one ideal interval maps x to (1 - gamma eps) x.
        Default 1 for eq. S1; 1 / eps (deadbeat) for the limit-aware design with a base eps.
    branch: root of the amplitude quadratic ("+", "-", "min"); default as
        :class:`mjosc.OscillatingFeedback` ("min" sampled, "+" classical).
    record_hz: recording rate (default 100 Hz).
    progress: show a tqdm bar on stderr.
    control_dt: controller period, rounded to whole steps (default: the preset's,
        2 ms for "ideal", 34 ms for the realistic diff drive, 10 ms for the realistic disk).
    tol_position, tol_heading: ``converged`` needs the final pose error within
        these (m, rad), no MuJoCo warning and a finite state; ``time_to_tolerance``
        the first time after which both hold to the end (defaults 1 cm, 0.02 rad).
    robot_options: keyword options for :func:`mjosc.physics.robots.make_robot` when a name is given.
    stepping: "period" (default: the command follows the sensors every control period) or
        "interval" (eq. S1 sampled: each interval one open-loop rollout, the unicycle map
        evaluated on the twin's predicted path; faster, and the command no longer reacts
        to the measured pose within an interval).
    model_params: per-run model changes, {"friction": mu, "mass_scale": s} (see MODEL_PARAMS).
    limits: "fit" (default on a robot with limits: the limit-aware
        :class:`mjosc.unicycle.parking.ParkingController` through ``command(t, pose)``
        every control period, with the robot's command latency and ``robot.sensing``;
        :mod:`mjosc.physics.limit_aware`), "clip" (eq. S1 at the literal eps, commands
        clipped to the limits) or "off" (default without limits: eq. S1 at the literal
        eps, not clipped by the controller; the actuators' ctrlrange still applies).
    controller_options: more options of the ParkingController with limits "fit"
        (margin, hold_eps, plan_options, window).
    fit_limits: eq. S1 with eps and gamma chosen so that the predicted peaks of |v| and |w|
        stay within the robot's limits (:func:`mjosc.unicycle.limits.choose_gamma_eps`;
        limits "clip" unless given; eps and gamma must not be given).
    sensing, pose_noise: the pose the limit-aware controller sees: "ground_truth" (default)
        or "odometry" (wheel encoders and the gyro, with its drift), plus Gaussian noise of
        standard deviations (m, rad) (default none); limits "fit" only.
    """
    robot = _robot(robot_or_name, preset, robot_options)
    if fit_limits:
        eps, gamma, limits = fit_eq_s1(robot, start, goal, eps=eps, gamma=gamma, limits=limits, branch=branch)
    limits = check_limits(limits, robot)
    robot = check_sensing(robot, sensing, pose_noise, limits)
    spec = _spec(robot, start=start, goal=goal, eps=eps, duration=duration, mode=mode, gamma=gamma, branch=branch,
                 record_hz=record_hz, control_dt=control_dt, tol_position=tol_position, tol_heading=tol_heading,
                 model_params=model_params, stepping=stepping, limits=limits)
    controller = make_controller(robot, spec.goal, eps=eps, gamma=gamma,
                                 options=controller_options) if limits == "fit" else None
    if limits != "fit" and controller_options:
        raise MjoscError("controller_options apply to limits 'fit' only")
    model = robot.model
    if spec.model_params:
        model = copy.copy(model)
        apply_model_params(lambda name: getattr(model, name), robot.model, spec.model_params)
    data = mujoco.MjData(model)
    if spec.model_params:
        mujoco.mj_setConst(model, data)
    v_max, w_max = _limits(robot, limits)
    kernel = make_kernel(robot, spec.goal, v_max, w_max, SCALAR_MATH)
    messages: list[str] = []
    bar = _progress_bar(robot, spec) if progress else None
    with mujoco_warnings_to(messages):  # into the record, not stdout and MUJOCO_LOG.TXT
        try:
            if controller is not None:
                return run_limit_aware(robot, model, data, spec, controller, kernel, messages=messages, progress=bar)
            _place(robot, model, data, spec)
            if spec.model_params:
                mujoco.mj_forward(model, data)  # set_pose computed with the robot's own model
            if stepping == "interval":
                vector = make_kernel(robot, spec.goal, v_max, w_max, ARRAY_MATH)
                log = engine.run_intervals(robot, model, data, spec, kernel, vector, progress=bar)
            else:
                log = engine.run_periods(robot, model, data, spec, kernel, progress=bar)
        finally:
            if bar is not None:
                bar.close()
    return _record(robot, spec, log, messages)


def _progress_bar(robot, spec):
    from tqdm import tqdm

    if spec.feedback is None:
        return tqdm(total=spec.timing.n_intervals, desc=f"{robot.name} limit-aware", unit="period",
                    file=sys.stderr, leave=False)
    return tqdm(total=spec.timing.n_intervals, desc=f"{robot.name} eps={spec.feedback.eps:g}", unit="interval",
                file=sys.stderr, leave=False)


def _per_robot(value, n: int, name: str) -> list:
    """A scalar (or dict) for every robot, or a sequence of n values."""
    if value is None or isinstance(value, (str, dict, int, float)):
        return [value] * n
    values = list(value)
    if len(values) != n:
        raise MjoscError(f"{name} must be one value or {n} values (one per start), got {len(values)}")
    return values


def run_closed_loops(
    robot_or_name,
    *,
    preset: str = "ideal",
    starts,
    goals=(0.0, 0.0, 0.0),
    eps,
    duration: float,
    mode="sampled",
    gamma=1.0,
    branch=None,
    record_hz: float = 100.0,
    control_dt: float | None = None,
    tol_position: float = 0.01,
    tol_heading: float = 0.02,
    robot_options: dict | None = None,
    model_params=None,
    nthread: int = 0,
    limits: str = "clip",
) -> list[RunRecord]:
    """N closed loops of one robot kind stepped together (``mujoco.batch.Batch``, per-period feedback).

    starts: (N, 3) world poses; goals: one pose or (N, 3); eps, gamma, mode, branch and
    model_params: one value for all or one per robot; nthread: the batch's threads (0: all CPUs).
    The other options are :func:`run_closed_loop`'s, shared.  Returns the N records in
    the order of ``starts``; robot i's equals ``run_closed_loop`` with its parameters and
    the same ``limits`` (to 1e-9; pass ``limits="clip"`` to run_closed_loop explicitly on a
    robot with limits, where its default is "fit").  A robot MuJoCo resets is failed in
    its own record while the others go on.  Robots whose segments are cut at different
    steps (eps not a multiple of the control period) run in separate batches.  Batches
    run eq. S1: limits "clip" (default) or "off"; the limit-aware design ("fit") runs one
    robot at a time (:func:`run_closed_loop`).
    """
    robot = _robot(robot_or_name, preset, robot_options)
    limits = check_limits(limits, robot)  # unknown names: the list of modes
    if limits == "fit":
        raise MjoscError("batched runs are eq. S1: limits 'clip' or 'off'; run the limit-aware design "
                         "(limits 'fit') one robot at a time with run_closed_loop", parameters=("limits",))
    starts = np.asarray(starts, float)
    if starts.ndim != 2 or starts.shape[1] != 3 or len(starts) < 1:
        raise MjoscError(f"starts must be an (N, 3) array of poses, got shape {starts.shape}")
    n = len(starts)
    goals = np.broadcast_to(np.asarray(goals, float), (n, 3)) if np.ndim(goals) == 1 else goals
    columns = [_per_robot(v, n, name) for v, name in ((list(goals), "goals"), (eps, "eps"), (mode, "mode"),
                                                       (gamma, "gamma"), (branch, "branch"),
                                                       (model_params, "model_params"))]
    specs = [_spec(robot, start=starts[i], goal=g, eps=e, duration=duration, mode=m, gamma=gm, branch=b,
                   record_hz=record_hz, control_dt=control_dt, tol_position=tol_position, tol_heading=tol_heading,
                   model_params=p, stepping="period", limits=limits)
             for i, (g, e, m, gm, b, p) in enumerate(zip(*columns))]
    nthread = int(positive_number(nthread, "nthread")) if nthread else 0
    records = [None] * n
    for members in _same_cuts(specs):
        batch_records = _run_batch(robot, [specs[i] for i in members], nthread)
        for i, record in zip(members, batch_records):
            records[i] = record
    return records


def _same_cuts(specs) -> list[list[int]]:
    """Indices of the robots whose segment plans cut the run alike (one batch each)."""
    batches: list[list[int]] = []
    for i, spec in enumerate(specs):
        for members in batches:
            if specs[members[0]].plan.same_cuts(spec.plan):
                members.append(i)
                break
        else:
            batches.append([i])
    return batches


def _feedback_groups(specs) -> list:
    """The batch's robots grouped by feedback (eps, gamma, mode, branch)."""
    keys: dict = {}
    for i, spec in enumerate(specs):
        f = spec.feedback
        keys.setdefault((f.eps, f.gamma, f.mode, f.branch), []).append(i)
    groups = []
    for members in keys.values():
        ids = slice(None) if len(members) == len(specs) else np.array(members)
        groups.append(engine.FeedbackGroup(members=np.array(members), ids=ids, feedback=specs[members[0]].feedback,
                                           plan=specs[members[0]].plan))
    return groups


def _run_batch(robot, specs, nthread: int) -> list[RunRecord]:
    """One ``mujoco.batch.Batch`` of robots with the same cuts: place, run, record."""
    from mujoco.batch import Batch

    batch = Batch(robot.model, len(specs), nthread=nthread)
    scratch = mujoco.MjData(robot.model)
    state = np.empty(batch.nstate)
    for i, spec in enumerate(specs):
        if spec.model_params:
            apply_model_params(lambda name, i=i: batch.expand(name)[i], robot.model, spec.model_params)
        _place(robot, robot.model, scratch, spec)
        mujoco.mj_getState(robot.model, scratch, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        batch.state[i] = state
    if any(spec.model_params for spec in specs):
        batch.set_const()
    goals = np.array([spec.goal for spec in specs]).T
    kernel = make_kernel(robot, goals, *_limits(robot, specs[0].limits), ARRAY_MATH)
    groups = _feedback_groups(specs)
    messages: list[str] = []
    with mujoco_warnings_to(messages):
        batch.bind("sensordata")  # bound before the call that computes it (a later binding reads zeros until then)
        batch.forward()
        result = engine.run_batch(robot, batch, specs, groups, kernel)
    logs = engine.batch_logs(robot, groups, result, kernel)
    twins = _group_twins(groups, specs, logs)
    return [_record(robot, spec, log, messages if log.failure else [], twin)
            for spec, log, twin in zip(specs, logs, twins)]


def _group_twins(groups, specs, logs) -> list:
    """The twins of each sampled-mode feedback group in one batched exact simulation, cut to each
    robot's record times (a failed robot's are a prefix of the others'); None for classical mode."""
    twins = [None] * len(specs)
    for group in groups:
        if group.feedback.mode != "sampled":
            continue  # an ODE solve per robot, as a single run
        members = [int(i) for i in group.members]
        longest = max(members, key=lambda i: len(logs[i].record_step))
        dt = specs[longest].timing.dt
        t = logs[longest].record_step * dt
        x0 = np.array([pose_to_brockett_unchecked(specs[i].start, specs[i].goal) for i in members])
        goals = np.array([specs[i].goal for i in members])
        states, poses = twin_path(group.feedback, x0, t, goals[:, None, :], dt)
        for row, i in enumerate(members):
            length = len(logs[i].record_step)
            twins[i] = (states[row, :length], poses[row, :length])
    return twins
