"""The closed loop's time plan: physics steps, control periods, sampling intervals, record instants.

* Physics steps of the model's ``timestep``; eps must be a whole number of them.
* The command is held over a control period of ``control_dt`` (rounded to whole
  steps) and evaluated at the period's midpoint, so the held value is a
  second-order approximation of u(t).  Periods restart at every sampling
  instant t_j = j eps, where the phase of eq. S1 restarts too.
* Records are taken every ``record_every`` steps (on period boundaries: a record
  instant also cuts a period), plus the final state.

A run is thus a sequence of *segments* (a period, or the part of one up to a
record instant), each with a constant command.  :func:`segment_plan` lists them.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from mjosc.errors import MjoscError

__all__ = ["ControlTiming", "SegmentPlan", "plan_timing", "segment_plan", "MAX_STEPS"]

#: The most physics steps of one run or one interval: beyond this a run takes hours and its
#: record does not fit in memory (a bound on every array sized by the plan).
MAX_STEPS = 50_000_000


@dataclass(frozen=True)
class ControlTiming:
    """Step counts of one run: ``dt`` (s) and, in steps, the interval, the run, the period and the record spacing."""

    dt: float
    interval_steps: int
    total_steps: int
    period_steps: int
    record_every: int

    @property
    def n_intervals(self) -> int:
        return -(-self.total_steps // self.interval_steps)


@dataclass(frozen=True)
class SegmentPlan:
    """Segments of a run (arrays of length K): first step, steps, midpoint offset from
    the interval start (s), whether a record is taken at the start, the interval index;
    ``interval_first``: index of each interval's first segment, with K appended."""

    start: np.ndarray
    length: np.ndarray
    t_mid: np.ndarray
    record: np.ndarray
    interval: np.ndarray
    interval_first: np.ndarray

    def same_cuts(self, other: "SegmentPlan") -> bool:
        """Whether both plans cut the run at the same steps (robots a batch can step together)."""
        return np.array_equal(self.start, other.start) and np.array_equal(self.length, other.length)

    def interval_lengths(self, ran: int, dt: float) -> np.ndarray:
        """The lengths (s) of the intervals that the first ``ran`` segments started: a last interval cut
        short (by the run's end or a failure) as far as its segments ran, none after them."""
        return np.bincount(self.interval[:ran], weights=self.length[:ran]) * dt if ran else np.zeros(0)


def plan_timing(timestep: float, eps: float, duration: float, control_dt: float, record_hz: float) -> ControlTiming:
    """Steps per interval, run, period and record; MjoscError naming the value when they are not whole or too many."""
    interval = eps / timestep
    total = duration / timestep
    for count, name, value, what in ((total, "duration", duration, "the run"), (interval, "eps", eps, "one interval")):
        if not count <= MAX_STEPS:  # also nan and inf
            raise MjoscError(f"{name} {value:g} s is {count:.3g} physics steps of {timestep:g} s for {what}, more than "
                             f"the limit {MAX_STEPS:,}; give a {'shorter' if name == 'duration' else 'smaller'} {name}",
                             parameters=(name,))
    if interval < 0.5:
        raise MjoscError(f"eps {eps:g} s is shorter than one physics step of {timestep:g} s; "
                         f"give eps as a multiple of {timestep:g}", parameters=("eps",))
    if abs(interval - round(interval)) > 1e-6 * max(1.0, interval):
        raise MjoscError(f"eps {eps:g} s is not a whole number of physics steps of {timestep:g} s; "
                         f"give eps as a multiple of {timestep:g}", parameters=("eps",))
    if round(total) < 1:
        raise MjoscError(f"duration {duration:g} s is shorter than one physics step of {timestep:g} s",
                         parameters=("duration",))
    return ControlTiming(dt=float(timestep), interval_steps=int(round(interval)), total_steps=int(round(total)),
                         period_steps=max(1, int(round(control_dt / timestep))),
                         record_every=max(1, int(round(1.0 / (record_hz * timestep)))))


def _interval_cuts(n0: int, n1: int, period: int, record_every: int) -> np.ndarray:
    """First steps of the segments of the interval [n0, n1): period starts from n0 and record instants."""
    first_record = -(-n0 // record_every) * record_every
    cuts = np.union1d(np.arange(n0, n1, period), np.arange(first_record, n1, record_every))
    return cuts.astype(np.int64)


@functools.lru_cache(maxsize=64)
def segment_plan(timing: ControlTiming) -> SegmentPlan:
    """All segments of the run, interval by interval (cached: runs of one timing share the read-only plan)."""
    step = timing.interval_steps
    pieces, cache = [], {}
    for j in range(timing.n_intervals):
        n0, n1 = j * step, min(timing.total_steps, (j + 1) * step)
        key = (n1 - n0, n0 % timing.record_every)  # intervals repeat: cut each shape once
        if key not in cache:
            cache[key] = _interval_cuts(n0, n1, timing.period_steps, timing.record_every) - n0
        pieces.append((n0 + cache[key], n1))
    start = np.concatenate([cuts for cuts, _ in pieces])
    ends = np.concatenate([np.append(cuts[1:], n1) for cuts, n1 in pieces])
    interval = np.concatenate([np.full(len(cuts), j) for j, (cuts, _) in enumerate(pieces)])
    length = ends - start
    t_mid = (start - interval * step + 0.5 * length) * timing.dt
    first = np.searchsorted(interval, np.arange(timing.n_intervals + 1))
    return SegmentPlan(start=start, length=length, t_mid=t_mid, record=start % timing.record_every == 0,
                       interval=interval, interval_first=first)
