"""The closed-loop engine: the loops that step MuJoCo under the oscillating feedback.

Three loops share one control period's code (:mod:`mjosc.physics.control`),
one stepping sequence (:mod:`mjosc.physics.stepping`) and one log
(:class:`RobotLog`), from which :mod:`mjosc.physics.closed_loop` makes the
records and metrics:

* :func:`run_periods`: one robot, command re-evaluated from the sensors every
  control period (the reference);
* :func:`run_intervals`: one robot, each sampling interval stepped open loop in
  one ``mujoco.rollout.rollout`` call, the unicycle map evaluated on the
  predicted (twin) path (``stepping="interval"``);
* :func:`run_batch`: N robots in a ``mujoco.batch.Batch``, every control period
  read, mapped, commanded and stepped at once;
* :func:`run_stepper`: one robot under any stepper ``command(t, pose) -> (v, w)``
  (the limit-aware :class:`mjosc.unicycle.parking.ParkingController`), called
  once per control period with the pose the robot measures, its commands
  applied through the robot's command queue (latency).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import mujoco.rollout
import numpy as np

from mjosc.physics.control import (Kernel, brockett_state, classical_controls, command, pose_parts,
                                   sampled_controls, sense, write_ctrl)
from mjosc.physics.stepping import (advance, advance_batch, diverged, diverged_one, divergence_reason,
                                    warning_counts)
from mjosc.physics.timing import ControlTiming, SegmentPlan
from mjosc.physics.twin import held_flow
from mjosc.unicycle.coords import continue_headings, yaw_from_quaternion

__all__ = ["RunSpec", "RobotLog", "run_periods", "run_intervals", "run_batch", "run_stepper"]


@dataclass
class RunSpec:
    """One robot's checked run: world start (heading wrapped once) and goal, its goal-frame
    start heading, the feedback, the time plan, tolerances and model parameters."""

    start: np.ndarray
    goal: np.ndarray
    heading0: float
    feedback: object
    timing: ControlTiming
    plan: SegmentPlan
    tol_position: float
    tol_heading: float
    model_params: dict
    stepping: str = "period"
    limits: str = "clip"


@dataclass
class RobotLog:
    """What a loop measured for one robot.

    record_*: step, qpos, (x, y, world heading), (v, w) commanded and applied at the record
    instants (R, ...); u1, u2, v, saturated: per segment run (K,), v the commanded
    forward speed (u2 None for :func:`run_stepper`, whose commands are (v, w)); lateral, longitudinal: slip
    at each segment's start; interval_x: measured Brockett state at each
    interval's start (and at the end, unless it failed); final_pose: (x, y, goal-frame heading).
    """

    record_step: np.ndarray
    record_qpos: np.ndarray
    record_pose: np.ndarray
    record_command: np.ndarray
    record_applied: np.ndarray
    u1: np.ndarray
    u2: np.ndarray | None
    saturated: np.ndarray
    lateral: np.ndarray
    longitudinal: np.ndarray
    interval_x: np.ndarray
    final_pose: tuple
    final_x: tuple
    warnings: dict
    failure: str | None
    v: np.ndarray | None = None


def _finish(robot, u1, u2, v, saturated, slip_rows, records, interval_x, final, numbers, failed) -> RobotLog:
    """The log of one robot once its loop ended: per-segment columns, records as arrays, sensordata rows slip."""
    lateral, longitudinal = robot.slip_arrays(np.array(slip_rows, float).reshape(len(u1), -1))
    step, qpos, pose, commanded, applied = zip(*records)
    return RobotLog(record_step=np.array(step), record_qpos=np.array(qpos), record_pose=np.array(pose, float),
                    record_command=np.array(commanded, float), record_applied=np.array(applied, float),
                    u1=u1, u2=u2, saturated=saturated, lateral=np.asarray(lateral),
                    longitudinal=np.asarray(longitudinal), interval_x=np.array(interval_x, float).reshape(-1, 3),
                    final_pose=final[:3], final_x=final[3], warnings=warning_counts(numbers),
                    failure=None if failed is None else divergence_reason(numbers), v=v)


def _end(data, counters, heading, records: list, failed, n_segments: int, spec: RunSpec, k: Kernel):
    """After a one-robot loop: (failed, final), a reset in the last segment failing the run; unless
    it failed, the final record appended (the last record's commands)."""
    if failed is None and diverged_one(counters):
        failed = n_segments
    final = _final(data.sensordata.tolist(), heading, records[-1][2], failed is not None, k)
    if failed is None:
        records.append((spec.timing.total_steps, data.qpos.copy(), (final[0], final[1], final[2] + k.goal_heading),
                        records[-1][3], records[-1][4]))
    return failed, final


def _final(sensors, heading, last_pose, failed, k: Kernel):
    """(x, y, heading, Brockett state) at the end: the sensors now, or the last record after a failure."""
    if failed:
        px, py, world_heading = last_pose
        heading = world_heading - k.goal_heading
        along, across = pose_parts(px, py, heading, k)
    else:
        px, py, heading, along, across = sense(sensors, heading, k)
    return px, py, heading, brockett_state(heading, along, across)


def run_periods(robot, model, data, spec: RunSpec, k: Kernel, *, progress=None) -> RobotLog:
    """One robot, its command re-evaluated from the sensors every control period (``progress``: a tqdm bar)."""
    plan, feedback, gth = spec.plan, spec.feedback, k.goal_heading
    sensordata, qpos, ctrl, numbers = data.sensordata, data.qpos, data.ctrl, data.warning.number
    counters = memoryview(numbers)  # the same live counters, read as ints (a third of numpy's per-read cost)
    starts, lengths, t_mid, record = (a.tolist() for a in (plan.start, plan.length, plan.t_mid, plan.record))
    leads = (robot.speed_lead * spec.timing.dt * plan.length).tolist()
    first = plan.interval_first.tolist()
    sampled = feedback.mode == "sampled"
    log_rows, slip_rows, records, interval_x = [], [], [], []
    heading, failed, j, next_interval = spec.heading0, None, -1, 0
    for s in range(len(starts)):
        if diverged_one(counters):
            failed = s
            break
        row = sensordata.tolist()  # one conversion; list indexing is cheap
        px, py, heading, along, across = sense(row, heading, k)
        if s == next_interval:
            j += 1
            next_interval = first[j + 1]
            if progress is not None:
                progress.update(1)
            x = brockett_state(heading, along, across)
            interval_x.append(x)
            if sampled:
                U1, U2 = sampled_controls(feedback, np.array(x), plan.t_mid[s:next_interval])
                U1, U2, offset = U1.tolist(), U2.tolist(), s
        if sampled:
            u1, u2 = U1[s - offset], U2[s - offset]
        else:
            u1, u2 = classical_controls(feedback, heading, along, across, t_mid[s])
        v, va, wa = command(u1, u2, along, across, leads[s], k)
        write_ctrl(ctrl, va, wa, k)
        if record[s]:
            records.append((starts[s], qpos.copy(), (px, py, heading + gth), (v, u1), (va, wa)))
        slip_rows.append(row)
        log_rows.append((u1, u2, v, va, wa))
        advance(model, data, lengths[s])
    failed, final = _end(data, counters, heading, records, failed, len(starts), spec, k)
    if failed is None:
        interval_x.append(final[3])
    u1, u2, v, v_applied, w_applied = np.array(log_rows, float).reshape(-1, 5).T
    return _finish(robot, u1, u2, v, (v != v_applied) | (u1 != w_applied), slip_rows, records, interval_x, final,
                   numbers, failed)


def run_intervals(robot, model, data, spec: RunSpec, k: Kernel, vector: Kernel, *, progress=None) -> RobotLog:
    """One robot, every sampling interval one open-loop rollout (sampled mode).

    The controls of the interval come from the measured state at its start; the
    unicycle map v = u2 + across u1 is evaluated on the held-control prediction
    instead of the measured pose.  ``vector`` is the kernel with numpy's functions.
    """
    plan, feedback = spec.plan, spec.feedback
    first, h = plan.interval_first.tolist(), plan.length * spec.timing.dt
    run = _IntervalRun(robot, model, data, spec, k)
    interval_x, heading, failed, b = [], spec.heading0, None, 0
    with mujoco.rollout.Rollout(nthread=0) as roller:  # one pool-less roller for the run's intervals
        for j in range(spec.timing.n_intervals):
            a, b = first[j], first[j + 1]
            if progress is not None:
                progress.update(1)
            px, py, heading, along, across = sense(data.sensordata.tolist(), heading, k)
            x = brockett_state(heading, along, across)
            interval_x.append(x)
            u1, u2 = sampled_controls(feedback, np.array(x), plan.t_mid[a:b])
            x1, x2, x3 = held_flow(x, u1, u2, h[a:b])
            v, va, wa = command(u1, u2, x2[:-1], 0.5 * (x3[:-1] + x1[:-1] * x2[:-1]),
                                  robot.speed_lead * h[a:b], vector)
            heading = run.interval(roller, a, b, heading, (u1, u2, v, va, wa))
            if diverged(run.numbers) or not run.end_finite:
                failed = b = run.segments_before_reset(a, b)
                break
    return run.log(b, heading, interval_x, failed)


class _IntervalRun:
    """The buffers of :func:`run_intervals`: one interval's rollout output (reused), the run's
    per-segment arrays (commands, sensor rows, headings, qpos at the segment start), filled in place."""

    def __init__(self, robot, model, data, spec: RunSpec, k: Kernel):
        self.robot, self.model, self.data, self.spec, self.k = robot, model, data, spec, k
        self.numbers, self.end_finite = data.warning.number, True
        n_segments, steps = len(spec.plan.start), spec.timing.interval_steps
        nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self.state0, self.states = np.empty((1, nstate)), np.empty((1, steps, nstate))
        self.sensors = np.empty((1, steps, model.nsensordata))
        self.controls = np.empty((5, n_segments))  # u1, u2, v (commanded), v and w applied
        self.rows, self.heading = np.empty((n_segments, model.nsensordata)), np.empty(n_segments)
        self.qpos, self.ctrl = np.empty((n_segments, model.nq)), np.empty((len(k.ctrl_rows), n_segments))
        plan = spec.plan  # each segment's first step from its interval's start: its row in the rollout's sensors
        self.offsets = plan.start - plan.start[plan.interval_first[plan.interval]]

    def interval(self, roller, a: int, b: int, heading: float, controls) -> float:
        """Step segments a..b open loop from the current state; returns the heading at the last segment start."""
        model, data, k, plan = self.model, self.data, self.k, self.spec.plan
        for row, values in zip(self.controls, controls):
            row[a:b] = values
        write_ctrl(self.ctrl[:, a:b], controls[3], controls[4], k)
        lengths = plan.length[a:b]
        nstep = int(plan.start[b - 1] + lengths[-1] - plan.start[a])
        states, sensors = self.states[:, :nstep], self.sensors[:, :nstep]
        mujoco.mj_getState(model, data, self.state0[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self.qpos[a] = data.qpos
        roller.rollout([model], [data], self.state0, np.repeat(self.ctrl[:, a:b].T, lengths, axis=0)[None],
                       nstep=nstep, state=states, sensordata=sensors, skip_checks=True)
        offsets = self.offsets[a:b]  # sensordata row i: the state after i steps
        rows = self.rows[a:b]
        np.take(sensors[0], offsets, axis=0, out=rows)
        self.qpos[a + 1:b] = states[0, offsets[1:] - 1, 1:1 + model.nq]  # state row i: after i + 1 steps
        headings = continue_headings(heading, yaw_from_quaternion(*rows[:, k.quat_adr:k.quat_adr + 4].T)
                                     - k.goal_heading)
        self.heading[a:b] = headings
        end = states[0, -1]
        mujoco.mj_setState(model, data, end, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        mujoco.mj_forward(model, data)
        self.end_finite = bool(np.isfinite(end).all())
        return float(headings[-1])

    def segments_before_reset(self, a: int, b: int) -> int:
        """After a failed interval a..b: the end of its segments that started before the step in which
        MuJoCo reset the simulation, so that nothing of the reset simulation is logged or recorded.

        The reset step r is where the clock restarts (state row r, after r + 1 steps); its sensor
        row, read after the reset, is of the reset simulation too.  A reset in the run's very
        first step leaves the clock as it was and keeps the interval (as does a non-finite state).
        """
        plan = self.spec.plan
        offsets = self.offsets[a:b]
        clock = np.concatenate([self.state0[:, 0], self.states[0, :offsets[-1] + plan.length[b - 1], 0]])
        restarted = np.flatnonzero(~(np.diff(clock) > 0))
        if not len(restarted):
            return b
        return a + int(np.searchsorted(offsets, restarted[0], side="left"))

    def log(self, ran: int, heading: float, interval_x: list, failed) -> RobotLog:
        """The log of the segments ran, the records among them, the final record unless it failed."""
        k, spec, data = self.k, self.spec, self.data
        gth = k.goal_heading
        kept = np.flatnonzero(spec.plan.record[:ran])
        rows = self.rows[kept]
        pose = np.stack([rows[:, k.pos_adr], rows[:, k.pos_adr + 1], self.heading[kept] + gth], axis=1)
        u1, u2, v, va, wa = self.controls[:, :ran]
        commanded, applied = np.stack([v[kept], u1[kept]], axis=1), np.stack([va[kept], wa[kept]], axis=1)
        steps, qpos = spec.plan.start[kept], self.qpos[kept]
        final = _final(data.sensordata.tolist(), heading, pose[-1], failed is not None, k)
        if failed is None:
            steps, qpos = np.append(steps, spec.timing.total_steps), np.vstack([qpos, data.qpos])
            pose = np.vstack([pose, (final[0], final[1], final[2] + gth)])
            commanded, applied = np.vstack([commanded, commanded[-1]]), np.vstack([applied, applied[-1]])
            interval_x.append(final[3])
        lateral, longitudinal = self.robot.slip_arrays(self.rows[:ran])
        return RobotLog(record_step=steps, record_qpos=qpos, record_pose=pose, record_command=commanded,
                        record_applied=applied, u1=u1, u2=u2, saturated=(v != va) | (u1 != wa),
                        lateral=np.asarray(lateral), longitudinal=np.asarray(longitudinal),
                        interval_x=np.array(interval_x, float).reshape(-1, 3), final_pose=final[:3],
                        final_x=final[3], warnings=warning_counts(self.numbers),
                        failure=None if failed is None else divergence_reason(self.numbers), v=v)


@dataclass
class FeedbackGroup:
    """Robots of a batch that share eps, gamma, mode and branch: their intervals start together.

    members: their rows in the batch; ids: the same as an index (a slice when they are all
    of them); plan: their segment plan (the batch's cuts, their interval starts and offsets).
    """

    members: np.ndarray
    ids: object
    feedback: object
    plan: SegmentPlan


def _group_controls(groups, s, heading, along, across, tables, interval_x):
    """Brockett inputs (u1, u2) of every robot for segment s, group by group."""
    u1, u2 = np.empty(heading.shape), np.empty(heading.shape)
    for g, group in enumerate(groups):
        ids, plan = group.ids, group.plan
        j = plan.interval[s]
        if plan.interval_first[j] == s:  # an interval starts: the gains are frozen here
            x = np.stack(brockett_state(heading[ids], along[ids], across[ids]), axis=-1)
            x = np.where(np.isfinite(x), x, 0.0)  # a robot MuJoCo reset is failed already; keep the rest going
            interval_x[g].append((s, x))
            if group.feedback.mode == "sampled":
                tables[g] = (s,) + sampled_controls(group.feedback, x, plan.t_mid[s:plan.interval_first[j + 1]])
        if group.feedback.mode == "sampled":
            first, table1, table2 = tables[g]
            u1[ids], u2[ids] = table1[:, s - first], table2[:, s - first]
        else:
            u1[ids], u2[ids] = classical_controls(group.feedback, heading[ids], along[ids], across[ids],
                                                   plan.t_mid[s])
    return u1, u2


def run_batch(robot, batch, specs, groups, k: Kernel):
    """N robots in ``batch`` (state loaded, forward done), every control period at once.

    Returns the per-segment and per-record arrays with a robot axis (filled in place as the
    run goes: no per-segment lists to stack afterwards), the groups' interval states, each
    robot's first failed segment (K + 1 when it never failed), and the final sensing;
    :func:`batch_logs` cuts them into one :class:`RobotLog` per robot.
    """
    plan = groups[0].plan
    sensors, ctrl, qpos = batch.bind("sensordata").T, batch.bind("ctrl").T, batch.bind("qpos")
    numbers = batch.warning[:, :, 1]
    starts, lengths, record = plan.start.tolist(), plan.length.tolist(), plan.record.tolist()
    leads = (robot.speed_lead * specs[0].timing.dt * plan.length).tolist()
    n, n_segments, n_records = batch.nsim, len(starts), int(np.count_nonzero(plan.record))
    heading = np.array([spec.heading0 for spec in specs], float)
    never = n_segments + 1
    failed_at = np.full(n, never)
    tables, interval_x = [None] * len(groups), [[] for _ in groups]
    log = _BatchLog(robot, n, n_segments, n_records, qpos.shape[1], sensors.shape[0])
    for s in range(n_segments):
        failed_at[diverged(numbers) & (failed_at == never)] = s
        px, py, heading, along, across = sense(sensors, heading, k)
        u1, u2 = _group_controls(groups, s, heading, along, across, tables, interval_x)
        v, va, wa = command(u1, u2, along, across, leads[s], k)
        write_ctrl(ctrl, va, wa, k)
        if record[s]:
            log.record(s, qpos, (px, py, heading + k.goal_heading), (v, u1), (va, wa))
        log.segment(s, u1, u2, (v != va) | (u1 != wa), sensors, v)
        advance_batch(batch, lengths[s])
    failed_at[diverged(numbers) & (failed_at == never)] = len(starts)
    final = sense(sensors, heading, k)
    return log, interval_x, failed_at, final, qpos.copy(), numbers.copy()


class _BatchLog:
    """The batch's logs as preallocated arrays: segments (K, N), records (R, ..., N) or (R, N, nq)."""

    def __init__(self, robot, n: int, n_segments: int, n_records: int, nq: int, nsensor: int):
        self.robot = robot
        self.u1, self.u2, self.v = np.empty((n_segments, n)), np.empty((n_segments, n)), np.empty((n_segments, n))
        self.saturated = np.empty((n_segments, n), bool)
        self._rows = np.empty((n, nsensor))
        lateral, longitudinal = robot.slip_arrays(self._rows[:1])
        self.lateral = np.empty((n_segments, n))
        self.longitudinal = np.empty((n_segments, n) + np.shape(longitudinal)[1:])
        self.record_cut, self.record_qpos = np.empty(n_records, int), np.empty((n_records, n, nq))
        self.record_pose, self.commanded = np.empty((n_records, 3, n)), np.empty((n_records, 2, n))
        self.applied, self.n_records = np.empty((n_records, 2, n)), 0

    def segment(self, s, u1, u2, saturated, sensors, v) -> None:
        self.u1[s], self.u2[s], self.saturated[s], self.v[s] = u1, u2, saturated, v
        self._rows[:] = sensors.T  # a copy: the bound array is live
        self.lateral[s], self.longitudinal[s] = self.robot.slip_arrays(self._rows)

    def record(self, s, qpos, pose, commanded, applied) -> None:
        r = self.n_records
        self.record_cut[r], self.record_qpos[r] = s, qpos
        for target, rows in ((self.record_pose, pose), (self.commanded, commanded), (self.applied, applied)):
            for row, values in enumerate(rows):
                target[r, row] = values
        self.n_records = r + 1


def batch_logs(robot, groups, result, k: Kernel) -> list[RobotLog]:
    """One :class:`RobotLog` per robot from :func:`run_batch`'s arrays (robot axis last)."""
    log, interval_x, failed_at, final, final_qpos, numbers = result
    n_segments, n = len(log.u1), len(failed_at)
    u1, u2, saturated, lateral, longitudinal = log.u1, log.u2, log.saturated, log.lateral, log.longitudinal
    commanded_v = log.v
    record_cut = log.record_cut
    plan = groups[0].plan
    record_step, record_qpos = plan.start[record_cut], log.record_qpos
    record_pose, commanded, applied = log.record_pose, log.commanded, log.applied
    kept = np.minimum(failed_at, n_segments)
    last = np.searchsorted(record_cut, kept) - 1  # each robot's last record before its failure
    last_pose = record_pose[last, :, np.arange(n)].T
    last_heading = last_pose[2] - k.goal_heading
    last_x = brockett_state(last_heading, *pose_parts(last_pose[0], last_pose[1], last_heading, k))
    final_x = brockett_state(final[2], final[3], final[4])
    place = {int(i): (g, row) for g, group in enumerate(groups) for row, i in enumerate(group.members)}
    logs = []
    for i in range(n):
        failed = failed_at[i] <= n_segments
        r = last[i] + 1
        steps, qpos, pose = record_step[:r], record_qpos[:r, i], record_pose[:r, :, i]
        cmd, app = commanded[:r, :, i], applied[:r, :, i]
        group, row = place[i]
        x_i = [x[row] for s, x in interval_x[group] if s < kept[i]]
        if failed:
            end = (last_pose[0, i], last_pose[1, i], last_heading[i])
            end_x = tuple(float(c[i]) for c in last_x)
        else:
            end = (final[0][i], final[1][i], final[2][i])
            end_x = tuple(float(c[i]) for c in final_x)
            steps, qpos = np.append(steps, plan.start[-1] + plan.length[-1]), np.vstack([qpos, final_qpos[i]])
            pose = np.vstack([pose, (end[0], end[1], end[2] + k.goal_heading[i])])
            cmd, app = np.vstack([cmd, cmd[-1]]), np.vstack([app, app[-1]])
            x_i.append(end_x)
        logs.append(RobotLog(
            record_step=steps, record_qpos=qpos, record_pose=pose, record_command=cmd, record_applied=app,
            u1=u1[:kept[i], i], u2=u2[:kept[i], i], saturated=saturated[:kept[i], i],
            lateral=lateral[:kept[i], i], longitudinal=longitudinal[:kept[i], i],
            interval_x=np.array(x_i, float).reshape(-1, 3), final_pose=end, final_x=end_x,
            warnings=warning_counts(numbers[i]), failure=divergence_reason(numbers[i]) if failed else None,
            v=commanded_v[:kept[i], i]))
    return logs


@dataclass
class StepperLog:
    """What :func:`run_stepper` measured besides the :class:`RobotLog`: one row per control period.

    period_t: the command times (P,); period_v, period_w: the stepper's commands (P,).
    """

    period_t: np.ndarray
    period_v: np.ndarray
    period_w: np.ndarray


def stepper_cuts(timing: ControlTiming):
    """Segments of a stepper run: (first steps, lengths, whether a control period starts, whether recorded)."""
    cuts = np.union1d(np.arange(0, timing.total_steps, timing.period_steps),
                      np.arange(0, timing.total_steps, timing.record_every)).astype(np.int64)
    lengths = np.diff(np.append(cuts, timing.total_steps))
    return cuts, lengths, cuts % timing.period_steps == 0, cuts % timing.record_every == 0


def run_stepper(robot, model, data, spec: RunSpec, stepper, queue, k: Kernel, *, progress=None):
    """One robot under ``stepper.command(t, pose)`` once per control period; returns (RobotLog, StepperLog).

    The pose the stepper gets is ``robot.measure_pose`` (ground truth unless
    ``robot.sensing`` is set); its command goes through ``queue`` (the robot's
    :class:`~mjosc.physics.robots.base.CommandQueue`: latency, then the robot's clip).
    The record holds the true pose.  ``progress`` advances once per control period.
    """
    dt, gth = spec.timing.dt, k.goal_heading
    qpos, numbers = data.qpos, data.warning.number
    counters = memoryview(numbers)  # read as ints, as run_periods does
    cuts, lengths, period_start, record = (a.tolist() for a in stepper_cuts(spec.timing))
    log_rows, slip_rows, records, periods = [], [], [], []
    heading, failed = spec.heading0, None
    v = w = va = wa = 0.0
    saturated = False
    for s in range(len(cuts)):
        if diverged_one(counters):
            failed = s
            break
        row = data.sensordata.tolist()
        px, py, heading, along, across = sense(row, heading, k)
        if period_start[s]:
            t = cuts[s] * dt
            v, w = stepper.command(t, robot.measure_pose(data, t))
            va, wa, saturated = queue.command(data, v, w)
            periods.append((t, v, w))
            if progress is not None:
                progress.update(1)
        if record[s]:
            records.append((cuts[s], qpos.copy(), (px, py, heading + gth), (v, w), (va, wa)))
        slip_rows.append(row)
        log_rows.append((w, v, saturated))
        advance(model, data, lengths[s])
    failed, final = _end(data, counters, heading, records, failed, len(cuts), spec, k)
    u1, commanded_v, sat = np.array(log_rows, float).reshape(-1, 3).T
    log = _finish(robot, u1, None, commanded_v, sat.astype(bool), slip_rows, records, (), final, numbers, failed)
    period_t, period_v, period_w = np.array(periods, float).reshape(-1, 3).T
    return log, StepperLog(period_t=period_t, period_v=period_v, period_w=period_w)
