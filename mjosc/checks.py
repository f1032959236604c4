"""Every input check, once: the public entry points of the API and the CLI call these.

Each check returns the value in its working type or raises
:class:`~mjosc.errors.MjoscError` with the offending value and the fix.  Hot
loops call the unchecked internals after one of these has passed.
"""

from __future__ import annotations

import math
import operator

import numpy as np

from mjosc.errors import MjoscError


def short_repr(value) -> str:
    """A short repr for messages (huge arrays are not dumped)."""
    text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    return text if len(text) <= 120 else text[:117] + "..."


_short = short_repr


def finite_number(value, name: str) -> float:
    """``value`` as a finite float."""
    if isinstance(value, (bool, np.bool_)):
        raise MjoscError(f"{name} must be a number, got {value!r}", parameters=(name,))
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise MjoscError(f"{name} must be a number, got {_short(value)}", parameters=(name,)) from None
    if not math.isfinite(number):
        raise MjoscError(f"{name} must be a finite number, got {value!r}", parameters=(name,))
    return number


def positive_number(value, name: str) -> float:
    """``value`` as a positive finite float."""
    try:
        number = finite_number(value, name)
    except MjoscError:
        raise MjoscError(f"{name} must be a positive finite number, got {_short(value)}", parameters=(name,)) from None
    if not number > 0:
        raise MjoscError(f"{name} must be a positive finite number, got {value!r}", parameters=(name,))
    return number


def nonnegative_number(value, name: str) -> float:
    """``value`` as a finite float >= 0."""
    number = finite_number(value, name)
    if number < 0:
        raise MjoscError(f"{name} must be >= 0, got {value!r}", parameters=(name,))
    return number


def whole_number(value, name: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """``value`` as an int (no silent truncation of 2.5), within [minimum, maximum]."""
    if isinstance(value, (bool, np.bool_)):
        raise MjoscError(f"{name} must be a whole number, got {value!r}", parameters=(name,))
    try:
        number = operator.index(value)
    except TypeError:
        try:
            as_float = float(value)
        except (TypeError, ValueError):
            raise MjoscError(f"{name} must be a whole number, got {_short(value)}", parameters=(name,)) from None
        if not math.isfinite(as_float) or as_float != int(as_float):
            raise MjoscError(f"{name} must be a whole number, got {value!r}", parameters=(name,)) from None
        number = int(as_float)
    if minimum is not None and number < minimum:
        raise MjoscError(f"{name} must be >= {minimum}, got {number}", parameters=(name,))
    if maximum is not None and number > maximum:
        raise MjoscError(f"{name} must be <= {maximum}, got {number}", parameters=(name,))
    return number


def choice(value, options, name: str) -> str:
    """``value`` if it is one of ``options`` (the message lists them)."""
    if value not in tuple(options):
        raise MjoscError(f"unknown {name} {value!r}; choose one of {', '.join(map(str, options))}", parameters=(name,))
    return value


def finite_vector(value, length: int, name: str, *, what: str = "") -> np.ndarray:
    """``value`` as a finite float array of shape (length,); ``what`` names the components."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    components = f" ({what})" if what else ""
    if array is None or array.shape != (length,):
        raise MjoscError(f"{name} must be {length} finite numbers{components}, got {_short(value)}", parameters=(name,))
    if not np.all(np.isfinite(array)):
        raise MjoscError(f"{name} must be {length} finite numbers{components}, got {_short(array)}", parameters=(name,))
    return array


def pose(value, name: str = "pose") -> np.ndarray:
    """A planar pose (x, y, theta) as a finite float array of shape (3,)."""
    return finite_vector(value, 3, name, what="x, y, theta")


def poses(value, name: str = "pose") -> np.ndarray:
    """One pose (3,) or a batch (..., 3) of finite poses."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise MjoscError(f"{name} must be numbers (x, y, theta), got {_short(value)}", parameters=(name,)) from None
    if array.ndim == 0 or array.shape[-1] != 3:
        raise MjoscError(f"{name} must have 3 components (x, y, theta) on its last axis, got shape {array.shape}", parameters=(name,))
    if not np.all(np.isfinite(array)):
        raise MjoscError(f"{name} must be finite, got {_short(array)}", parameters=(name,))
    return array


def state(value, n: int, name: str = "x") -> np.ndarray:
    """A state of an n-dimensional system as a finite float array of shape (n,)."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise MjoscError(f"{name} must be {n} finite numbers, got {_short(value)}", parameters=(name,)) from None
    if array.shape != (n,):
        raise MjoscError(f"{name} must have shape ({n},), got shape {array.shape}", parameters=(name,))
    if not np.all(np.isfinite(array)):
        raise MjoscError(f"{name} must be finite, got {_short(array)}", parameters=(name,))
    return array


def bounded_count(count: float, limit: int, what: str, fix: str) -> int:
    """``count`` (a float, possibly inf) as an int when it is at most ``limit``.

    For every quantity that sizes an array or a loop (grid points, intervals,
    frames, steps), checked before anything is allocated; the message gives the
    limit and ``fix`` says which input to change.
    """
    if not count <= limit:  # also catches nan and inf
        shown = f"{count:,}" if isinstance(count, int) else f"{count:.3g}"
        raise MjoscError(f"{what} would be {shown}, more than the limit {limit:,}; {fix}")
    return int(count)
