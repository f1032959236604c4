"""MuJoCo robots: the rolling disk and the differential drive (driven as unicycles) and the car.

``ROBOTS`` maps a name to its class; :func:`make_robot` builds one by name with a
preset ("ideal" or "realistic", documented in each robot's module).
"""

from __future__ import annotations

import inspect

from mjosc.checks import choice
from mjosc.errors import MjoscError
from mjosc.physics.robots.base import PRESETS, CommandQueue, Robot
from mjosc.physics.robots.car import Car
from mjosc.physics.robots.diffdrive import DiffDrive
from mjosc.physics.robots.disk import RollingDisk
from mjosc.physics.robots.sensing import PoseSensing

ROBOTS = {"disk": RollingDisk, "diffdrive": DiffDrive, "car": Car}

__all__ = ["ROBOTS", "PRESETS", "Robot", "RollingDisk", "DiffDrive", "Car", "CommandQueue", "PoseSensing", "make_robot"]


def _option_names(cls) -> list[str]:
    """The keyword options of a robot class (preset aside): its constructor's, then each base's that
    the one before passes ``**options`` on to, up to :class:`Robot`, without ``cls.fixed_options``."""
    names: list[str] = []
    for klass in cls.__mro__:
        if "__init__" not in vars(klass):
            continue  # e.g. a variant's class: its base's constructor
        parameters = inspect.signature(klass.__init__).parameters.values()
        names += [p.name for p in parameters if p.name not in ("self", "preset", *names)
                  and p.kind in (inspect.Parameter.KEYWORD_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)]
        if klass is Robot or not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters):
            break
    return [name for name in names if name not in cls.fixed_options]


def make_robot(name: str, *, preset: str = "ideal", **options) -> Robot:
    """Build the robot ``name`` ("disk", "diffdrive" or "car") with a preset and keyword options.

    Options are the robot class's keyword arguments (e.g. ``timestep``,
    ``v_max``, ``w_max``, ``friction``, ``mass_scale``; ``chassis="free"|"planar"``
    for the diff drive and the car).
    """
    if name not in ROBOTS:
        raise MjoscError(f"unknown robot {name!r}; choose one of {', '.join(ROBOTS)}", parameters=("robot",))
    choice(preset, PRESETS, "preset")
    known = _option_names(ROBOTS[name])
    for option in options:
        if option not in known and option not in ROBOTS[name].fixed_options:  # those: the robot says why
            raise MjoscError(f"{option} is not an option of the {name} robot (its options: {', '.join(known)}); "
                             "drop it", parameters=(option,))
    try:
        return ROBOTS[name](preset=preset, **options)
    except TypeError as exc:
        raise MjoscError(f"bad option for robot {name!r}: {exc}") from None
