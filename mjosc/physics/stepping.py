"""Stepping MuJoCo, its divergence check and its warnings: one home for the closed loop and the envs.

A control period is stepped as ``mj_step2``, ``mj_step(n - 1)``, ``mj_step1``:
bitwise the same physics as ``n`` calls of ``mj_step``, but the sensors then
describe the current state (after a plain ``mj_step`` they lag it by one step).
It needs the state made consistent by ``mj_step1`` or ``mj_forward`` before.
A batch does the same with ``Batch.step(nstep=n, stage=mjSTAGE_VEL)`` (measured
bit-identical to the single-data sequence).

MuJoCo resets a simulation whose position, velocity or acceleration is bad
(NaN, inf or beyond ``mujoco.mjMAXVAL``) and raises the warning counter
BADQPOS, BADQVEL or BADQACC: :func:`diverged` reads those counters.
"""

from __future__ import annotations

import contextlib
import math

import mujoco
import numpy as np

from mjosc.errors import MjoscError

__all__ = ["RESET_WARNINGS", "advance", "advance_batch", "warning_numbers", "warning_counts", "diverged", "diverged_one",
           "check_representable", "mujoco_warnings_to"]

#: The warnings with which MuJoCo reports that it reset a simulation.
RESET_WARNINGS = (int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQVEL),
                  int(mujoco.mjtWarning.mjWARN_BADQACC))
_POSITION, _VELOCITY, _ACCELERATION = RESET_WARNINGS
_WARNING_NAMES = tuple(mujoco.mjtWarning(i).name for i in range(int(mujoco.mjtWarning.mjNWARNING)))
_STAGE_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)


def advance(model: mujoco.MjModel, data: mujoco.MjData, nstep: int) -> None:
    """``nstep`` physics steps, the sensors left describing the new state."""
    mujoco.mj_step2(model, data)
    if nstep > 1:
        mujoco.mj_step(model, data, nstep - 1)
    mujoco.mj_step1(model, data)


def advance_batch(batch, nstep: int) -> None:
    """:func:`advance` for every simulation of a ``mujoco.batch.Batch``."""
    batch.step(nstep=nstep, stage=_STAGE_VEL)


def warning_numbers(data: mujoco.MjData) -> np.ndarray:
    """MuJoCo's warning counters of one MjData, a live (mjNWARNING,) view; a batch has them as ``batch.warning[..., 1]``."""
    return data.warning.number


def warning_counts(numbers) -> dict:
    """{warning name: count} of the counters that are non-zero."""
    return {name: int(n) for name, n in zip(_WARNING_NAMES, np.asarray(numbers).tolist()) if n > 0}


def diverged(numbers):
    """Whether MuJoCo reset the simulation(s): counters (..., mjNWARNING) -> bool (...).

    Three reads and two sums: cheap enough for a hot loop on one robot's live
    ``data.warning.number`` and vectorized over a batch's ``batch.warning[..., 1]``.
    """
    return numbers[..., _POSITION] + numbers[..., _VELOCITY] + numbers[..., _ACCELERATION] > 0


def diverged_one(numbers) -> bool:
    """:func:`diverged` of one simulation's (mjNWARNING,) counters on three element reads
    (a third of the cost of the general form: the check of every control period; a
    ``memoryview`` of ``data.warning.number`` reads them as Python ints, cheaper again)."""
    return numbers[_POSITION] + numbers[_VELOCITY] + numbers[_ACCELERATION] > 0


def divergence_reason(numbers) -> str:
    """The run's failure text for counters of a simulation that :func:`diverged`."""
    bad = "acceleration" if np.asarray(numbers)[_ACCELERATION] else "position or velocity"
    return f"MuJoCo reset the simulation after a bad {bad}"


#: Poses further out than this (m, rad) lose MuJoCo's float64 precision at the goal's scale.
MAX_POSE = 1e6


def check_representable(pose, name: str = "start") -> None:
    """Refuse a pose too far out to simulate at the goal's scale (a coordinate beyond :data:`MAX_POSE`)."""
    largest = max(abs(float(v)) for v in np.asarray(pose, float).reshape(-1))
    if not math.isfinite(largest) or largest > MAX_POSE:
        raise MjoscError(f"{name} {np.asarray(pose).tolist()} is too far out: each coordinate (m, rad) must be at most "
                         f"{MAX_POSE:g} in size; choose one nearer the origin", parameters=(name,))


@contextlib.contextmanager
def mujoco_warnings_to(messages: list):
    """Collect MuJoCo's warning texts into ``messages`` (not stdout and MUJOCO_LOG.TXT) inside the block."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(messages.append)
    try:
        yield messages
    finally:
        mujoco.set_mju_user_warning(previous)
