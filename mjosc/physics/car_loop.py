"""The car's closed loop: the degree-2 oscillating feedback on the MuJoCo car, against its kinematic twin.

The feedback is :class:`mjosc.SecondOrderFeedback` on :func:`mjosc.systems.kinematic_car`
with the robot's wheelbase, through the chained-form chart (docs/second_order.md):
at each sampling instant t_j = j eps the car's state relative to the goal,
q = (x, y, theta, phi) from the sensors, gives z_j = Phi(q) and the gains of eq.
Sigma2; the chained inputs u(s) and the chained path z(s) of the interval then
follow in closed form (so the ideal car lands on Phi^-1((1 - gamma eps) z_j)).

Every control period maps them to the car's commands through the *measured*
heading: v = u1 / cos(theta), the speed that makes x' = u1, and the steering angle
phi = arctan(L z2 cos^3 theta) that puts z2 = tan(phi) / (L cos^3 theta) on its
planned value at the period's end.  The steering servo is a position loop, so the
plan's steering angle, not its rate, is commanded.

The twin is the kinematic car under the same feedback, simulated exactly (the
closed-form chained path, interval by interval).  The *interval prediction error*
starts the ideal car from MuJoCo's measured state at t_j: its gap in position to
the measured state at t_(j+1).  The run's metrics are those of :func:`run_closed_loop`
(:data:`CAR_METRIC_KEYS`: ``final_chained_norm`` instead of ``final_brockett_norm``).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from mjosc import checks
from mjosc.errors import MjoscError
from mjosc.physics.metrics import METRIC_KEYS, drive_metrics, run_metrics
from mjosc.physics.record import RunRecord, format_number
from mjosc.physics.robots import make_robot
from mjosc.physics.robots.car import Car
from mjosc.physics.stepping import (advance, check_representable, divergence_reason, diverged, mujoco_warnings_to,
                                    warning_counts)
from mjosc.physics.timing import ControlTiming, SegmentPlan, plan_timing, segment_plan
from mjosc.theory.design import check_eps
from mjosc.theory.lyapunov import scaled
from mjosc.theory.second_order import SECOND_ORDER_BRANCHES
from mjosc.theory.second_order_feedback import SecondOrderFeedback
from mjosc.theory.systems import car_to_chained, kinematic_car
from mjosc.unicycle.coords import from_goal_frame_unchecked, to_goal_frame_unchecked, wrap_angle

__all__ = ["CAR_METRIC_KEYS", "CarRunRecord", "car_feedback", "check_car_gamma", "car_twin_path", "run_car_loop"]

CAR_METRIC_KEYS = tuple("final_chained_norm" if key == "final_brockett_norm" else key for key in METRIC_KEYS)
#: gamma eps when gamma is not given: one ideal interval halves the chained state.
DEFAULT_CONTRACTION = 0.5


@dataclass
class CarRunRecord(RunRecord):
    """A :class:`~mjosc.physics.record.RunRecord` of the car.

    ``brockett`` and ``twin_brockett`` hold the chained states z = Phi(q) (R, 4) of the
    goal-frame car states ``state`` and ``twin_state`` (R, 4: x, y, theta, phi);
    ``command`` and ``applied`` are (v, phi) before and after the limits.
    """

    state: np.ndarray = field(default=None, repr=False)
    twin_state: np.ndarray = field(default=None, repr=False)
    panel_title: str = "error to goal |z(t)| (chained form)"

    def summary(self) -> str:
        """The unicycle robots' summary, with the chained norm in place of the Brockett one."""
        shared = dict(self.metrics, final_brockett_norm=self.metrics["final_chained_norm"])
        lines = RunRecord.summary(replace(self, metrics=shared)).split("\n")
        lines[2] = f"  final |z| (chained)    {format_number(self.metrics['final_chained_norm'])}"
        return "\n".join(lines)


@dataclass
class _CarSpec:
    """One checked car run: goal-frame start state, world goal, feedback, time plan, tolerances."""

    start: np.ndarray
    goal: np.ndarray
    feedback: SecondOrderFeedback
    gamma: float
    timing: ControlTiming
    plan: SegmentPlan
    tol_position: float
    tol_heading: float


def check_car_gamma(eps: float, gamma: float | None) -> float:
    """gamma of V = gamma |z|^2 / 2 (default 0.5 / eps: z halves every ideal interval); gamma eps < 2."""
    gamma = DEFAULT_CONTRACTION / eps if gamma is None else checks.positive_number(gamma, "gamma")
    if not gamma * eps < 2.0:
        raise MjoscError(f"gamma eps = {gamma * eps:g} must be < 2 (one interval maps z to (1 - gamma eps) z); "
                         f"choose gamma < {2.0 / eps:g}")
    return gamma


def car_feedback(wheelbase: float, eps: float, gamma: float | None = None, branch: str | None = None):
    """The degree-2 feedback of the kinematic car, V = gamma |z|^2 / 2 in chained coordinates
    (:func:`check_car_gamma`)."""
    eps = check_eps(eps)
    return SecondOrderFeedback(kinematic_car(wheelbase), eps, V=scaled(check_car_gamma(eps, gamma), 4),
                               branch=branch)


def car_twin_path(feedback: SecondOrderFeedback, q0, t) -> np.ndarray:
    """The kinematic car's states (x, y, theta, phi) at the times t from q0, simulated exactly."""
    t = np.asarray(t, float)
    eps = feedback.eps
    interval = np.minimum(np.floor(t / eps + 1e-9).astype(int), int(np.ceil(t[-1] / eps - 1e-9)))
    states = np.empty((len(t), 4))
    q = np.asarray(q0, float)
    for j in range(int(interval.max()) + 1):
        gains = feedback.gains(q)
        here = interval == j
        states[here] = gains.path(t[here] - j * eps)
        q = gains.path(eps)
    return states


def _check_start(start, goal, steer_max: float) -> tuple[np.ndarray, np.ndarray]:
    """World start (x, y, theta[, phi]) and goal -> the goal-frame start state (4,), the goal (3,)."""
    if np.shape(start) not in ((3,), (4,)):
        raise MjoscError(f"start needs (x, y, theta) or (x, y, theta, phi), got {checks.short_repr(start)}",
                         parameters=("start",))
    start = checks.finite_vector(np.append(start, 0.0) if np.shape(start) == (3,) else start, 4, "start",
                                 what="x, y, theta[, phi]")
    goal = checks.pose(goal, "goal")
    check_representable(start, "start")
    q0 = np.append(to_goal_frame_unchecked(start[:3], goal), start[3])
    q0[2] = wrap_angle(q0[2])
    if abs(q0[2]) >= math.pi / 2:
        raise MjoscError(f"the car's start heading is {q0[2]:.3g} rad from the goal's; the chained-form chart "
                         "needs less than pi/2: turn the start or the goal")
    if abs(q0[3]) > steer_max:
        raise MjoscError(f"start steering angle {q0[3]:g} rad is beyond the car's range +-{steer_max:g} rad")
    return q0, np.asarray(goal, float)


class _Sensing:
    """The car's state relative to the goal from its sensors."""

    def __init__(self, robot: Car, goal):
        self.robot, self.goal = robot, goal
        self.cos, self.sin = math.cos(goal[2]), math.sin(goal[2])

    def state(self, data) -> tuple[np.ndarray, tuple]:
        """(goal-frame state (4,), world pose (3,))."""
        x, y, theta = self.robot.read_pose(data)
        dx, dy = x - self.goal[0], y - self.goal[1]
        q = np.array([self.cos * dx + self.sin * dy, -self.sin * dx + self.cos * dy,
                      math.remainder(theta - self.goal[2], 2 * math.pi), self.robot.read_steer(data)])
        return q, (x, y, theta)


@dataclass
class _CarLog:
    records: list
    slip_rows: list
    saturated: list
    interval_q: list
    predicted: list
    failure: str | None
    numbers: np.ndarray
    commands: list = field(default_factory=list)  # (step, speed, steering angle) of every control period


def _interval_plan(gains, plan: SegmentPlan, a: int, b: int, dt: float):
    """Chained inputs at the segments' midpoints and the planned z2 at their ends."""
    ends = plan.t_mid[a:b] + 0.5 * plan.length[a:b] * dt
    return gains.chained.control(plan.t_mid[a:b]), gains.chained_state(ends)[:, 1]


def _car_commands(u1, z2, theta, wheelbase):
    """(v, phi) that realize (u1, z2) at the measured heading theta."""
    c = math.cos(theta)
    return u1 / c, math.atan(wheelbase * z2 * c**3)


def _loop(robot: Car, model, data, spec: _CarSpec, progress) -> _CarLog:
    """Step MuJoCo period by period; the gains are solved at every sampling instant."""
    plan, feedback, dt = spec.plan, spec.feedback, spec.timing.dt
    sensing, queue = _Sensing(robot, spec.goal), robot.command_queue()
    numbers = data.warning.number
    log = _CarLog([], [], [], [], [], None, numbers)
    first = plan.interval_first.tolist()
    j, next_interval = -1, 0
    for s in range(len(plan.start)):
        if diverged(numbers):
            log.failure = divergence_reason(numbers)
            break
        q, pose = sensing.state(data)
        if s == next_interval:
            j, next_interval = j + 1, first[j + 2]
            if progress is not None:
                progress.update(1)
            try:
                gains = feedback.gains(q)
            except MjoscError as exc:  # the car left the chart (|theta| >= pi/2) or Sigma2 failed
                log.failure = f"no gains at t = {plan.start[s] * dt:g} s: {exc}"
                break
            log.interval_q.append(q)
            log.predicted.append(gains.path(feedback.eps))
            u, z2, offset = *_interval_plan(gains, plan, s, next_interval, dt), s
            if s == 0:
                queue.reset(*_car_commands(u[0, 0], z2[0], q[2], robot.wheelbase))
        v, phi = _car_commands(u[s - offset, 0], z2[s - offset], q[2], robot.wheelbase)
        v_applied, phi_applied, saturated = queue.command(data, v, phi)
        log.commands.append((plan.start[s], v, phi))
        if plan.record[s]:
            log.records.append((plan.start[s], data.qpos.copy(), pose, q, (v, phi), (v_applied, phi_applied)))
        log.slip_rows.append(data.sensordata.copy())
        log.saturated.append(saturated)
        advance(model, data, int(plan.length[s]))
    if log.failure is None and diverged(numbers):
        log.failure = divergence_reason(numbers)
    if log.failure is None:
        q, pose = sensing.state(data)
        log.interval_q.append(q)
        log.records.append((spec.timing.total_steps, data.qpos.copy(), pose, q) + log.records[-1][4:])
    return log


def _prediction_errors(log: _CarLog, spec: _CarSpec) -> np.ndarray:
    """Position gap (m) between the ideal car's landing point and the measured state, per full interval."""
    complete = spec.timing.total_steps // spec.timing.interval_steps
    count = min(complete, len(log.interval_q) - 1, len(log.predicted))
    if count <= 0:
        return np.zeros(0)
    predicted = np.array(log.predicted[:count])
    measured = np.array(log.interval_q[1:count + 1])
    return np.hypot(*(predicted[:, :2] - measured[:, :2]).T)


def _chained_or_nan(state, wheelbase: float) -> np.ndarray:
    """car_to_chained row by row; NaN where a state is outside the chart (|theta| or |phi| >= pi/2) or not finite."""
    inside = np.all(np.isfinite(state), axis=1) & np.all(np.abs(state[:, 2:]) < math.pi / 2, axis=1)
    chained = np.full_like(state, np.nan)
    chained[inside] = car_to_chained(state[inside], wheelbase)
    return chained


def _drive(robot: Car, spec: _CarSpec, log: _CarLog, t, pose, twin_pose) -> dict:
    """Time to tolerance, commanded peaks and accelerations; the yaw rate is v tan(phi) / wheelbase.

    The car starts rolling with the t = 0 speed at its start steering angle (:func:`_start_speed`):
    the commands' first difference is from them (before the clip), not from rest."""
    steps, speed, steer = (np.array(column, float) for column in zip(*log.commands)) if log.commands else \
        (np.zeros(0),) * 3
    v0, phi0 = _start_speed(spec), float(spec.start[3])
    return drive_metrics(t=t, pose=pose, twin_pose=twin_pose, goal=spec.goal, command_t=steps * spec.timing.dt,
                         command_v=speed, command_w=speed * np.tan(steer) / robot.wheelbase,
                         period=spec.timing.period_steps * spec.timing.dt, track=robot.track,
                         interval_lengths=spec.plan.interval_lengths(len(log.saturated), spec.timing.dt),
                         tol_position=spec.tol_position, tol_heading=spec.tol_heading,
                         initial=(v0, v0 * math.tan(phi0) / robot.wheelbase))


def _record(robot: Car, spec: _CarSpec, log: _CarLog, messages: list) -> CarRunRecord:
    """The run's record and metrics from what the loop measured."""
    steps, qpos, pose, state, commanded, applied = (np.array(column) for column in zip(*log.records))
    t = steps * spec.timing.dt
    twin_state = car_twin_path(spec.feedback, spec.start, t)
    twin_pose = from_goal_frame_unchecked(twin_state[:, :3], spec.goal)
    chained = _chained_or_nan(state, robot.wheelbase)
    finite = bool(np.all(np.isfinite(chained)))
    segments = len(log.saturated)
    lateral, longitudinal = robot.slip_arrays(np.array(log.slip_rows).reshape(segments, -1))
    errors = _prediction_errors(log, spec) if finite else np.zeros(0)
    metrics = run_metrics(
        final_pose=(pose[-1, 0], pose[-1, 1], state[-1, 2]), goal=spec.goal, final_x=chained[-1], pose=pose,
        twin_pose=twin_pose, prediction_errors=errors,
        lateral=lateral, longitudinal=longitudinal, seg_steps=spec.plan.length[:segments],
        saturated=np.array(log.saturated, float), warnings=warning_counts(log.numbers),
        failed=log.failure is not None, tol_position=spec.tol_position, tol_heading=spec.tol_heading,
        drive=_drive(robot, spec, log, t, pose, twin_pose))
    metrics = {("final_chained_norm" if key == "final_brockett_norm" else key): value
               for key, value in metrics.items()}
    feedback = spec.feedback
    return CarRunRecord(
        robot=robot, preset=robot.preset, eps=feedback.eps, mode="sampled", gamma=spec.gamma,
        start=from_goal_frame_unchecked(spec.start[:3], spec.goal), goal=spec.goal, t=t, qpos=qpos, pose=pose,
        twin_pose=twin_pose, brockett=chained, twin_brockett=car_to_chained(twin_state, robot.wheelbase),
        command=commanded, applied=applied, metrics=metrics, branch=feedback.branch,
        interval_prediction_error=errors, failure=log.failure,
        warning_messages=list(messages), state=state, twin_state=twin_state)


def run_car_loop(
    robot_or_name="car",
    *,
    preset: str = "ideal",
    start,
    goal=(0.0, 0.0, 0.0),
    eps: float,
    duration: float,
    gamma: float | None = None,
    branch: str | None = None,
    record_hz: float = 100.0,
    control_dt: float | None = None,
    tol_position: float = 0.01,
    tol_heading: float = 0.02,
    robot_options: dict | None = None,
    progress: bool = False,
) -> CarRunRecord:
    """Run the degree-2 oscillating feedback on the MuJoCo car and its kinematic twin (sampled mode).

    Parameters
    ----------
    robot_or_name: a :class:`~mjosc.physics.robots.car.Car` (its own preset is used) or ``"car"``.
    preset: "ideal" (default) or "realistic", when a name is given.
    start: world (x, y, theta) or (x, y, theta, phi) of the rear-axle midpoint (phi: steering
        angle, default 0); its heading must be within pi/2 of the goal's (the chart's domain).
    goal: world pose (x, y, theta).
    eps: sampling interval (s), a whole number of physics steps.
    duration: simulated time (s).
    gamma: V = gamma |z|^2 / 2 in chained coordinates; one ideal interval maps z to
        (1 - gamma eps) z.  Default 0.5 / eps (z halves every interval); gamma eps < 2.
    branch: roots of eq. Sigma2: "min" (default), "+" or "-".
    record_hz, control_dt, tol_position, tol_heading, robot_options, progress: as
        :func:`mjosc.physics.closed_loop.run_closed_loop`.
    """
    robot = make_robot(robot_or_name, preset=preset, **(robot_options or {})) if isinstance(robot_or_name, str) \
        else robot_or_name
    if not isinstance(robot, Car):
        raise MjoscError(f"run_car_loop needs the car, got {robot!r}; use run_closed_loop for unicycle robots")
    if branch is not None:
        checks.choice(branch, SECOND_ORDER_BRANCHES, "branch")
    q0, goal = _check_start(start, goal, robot.steer_max)
    if eps is None:
        raise MjoscError("eps is required for the car (e.g. eps 2 for the ideal preset, 8 for the realistic one)",
                         parameters=("eps",))
    eps = check_eps(eps)
    gamma = check_car_gamma(eps, gamma)
    feedback = car_feedback(robot.wheelbase, eps, gamma, branch)
    control_dt = robot.control_dt if control_dt is None else checks.positive_number(control_dt, "control_dt")
    timing = plan_timing(robot.timestep, feedback.eps, checks.positive_number(duration, "duration"), control_dt,
                         checks.positive_number(record_hz, "record_hz"))
    spec = _CarSpec(start=q0, goal=goal, feedback=feedback, gamma=gamma, timing=timing, plan=segment_plan(timing),
                    tol_position=checks.positive_number(tol_position, "tol_position"),
                    tol_heading=checks.positive_number(tol_heading, "tol_heading"))
    return _run(robot, spec, progress)


def _start_speed(spec: _CarSpec) -> float:
    """The car's speed command at t = 0 from the start, before the clip: v = u1(0) / cos(theta)."""
    u = spec.feedback.gains(spec.start).chained.control(0.0)
    return float(u[0] / math.cos(spec.start[2]))


def _run(robot: Car, spec: _CarSpec, progress: bool) -> CarRunRecord:
    model = robot.model
    data = mujoco.MjData(model)
    v0 = _start_speed(spec)
    messages: list[str] = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=spec.timing.n_intervals, desc=f"car eps={spec.feedback.eps:g}", unit="interval",
                   file=sys.stderr, leave=False)
    with mujoco_warnings_to(messages):
        world = np.append(from_goal_frame_unchecked(spec.start[:3], spec.goal), spec.start[3])
        robot.set_state(data, world, v=float(robot.clip_command(v0, spec.start[3])[0]))
        try:
            log = _loop(robot, model, data, spec, bar)
        finally:
            if bar is not None:
                bar.close()
    return _record(robot, spec, log, messages)
