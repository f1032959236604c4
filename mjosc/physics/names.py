"""The physics layer's option names, without MuJoCo: the command line's choices come from here.

Each tuple is re-exported from the module that uses it (``PRESETS`` and ``CHASSIS`` from
:mod:`mjosc.physics.robots.base`, ``LIMIT_MODES`` from :mod:`mjosc.physics.limit_aware`,
``STEPPINGS`` from :mod:`mjosc.physics.closed_loop`, the sensing kinds from
:mod:`mjosc.physics.robots.sensing`), so building a parser does not import MuJoCo.
"""

from __future__ import annotations

__all__ = ["ROBOT_NAMES", "PRESETS", "CHASSIS", "STEPPINGS", "LIMIT_MODES", "SENSING_KINDS"]

#: The MuJoCo robots, the keys of :data:`mjosc.physics.robots.ROBOTS`.
ROBOT_NAMES = ("disk", "diffdrive", "car")

#: The robots' presets of contact and actuator settings.
PRESETS = ("ideal", "realistic")

#: The diff drive's and the car's chassis: a free joint, or planar (no pitch or roll).
CHASSIS = ("free", "planar")

#: How a run steps MuJoCo: "period" (feedback every control period, the reference) or
#: "interval" (each sampling interval open loop on the predicted path, sampled mode only).
STEPPINGS = ("period", "interval")

#: How a run treats the robot's limits: "fit" (the limit-aware design), "clip" (eq. S1 at the literal eps,
#: commands clipped to the limits), "off" (eq. S1 at the literal eps, no clipping by the controller).
LIMIT_MODES = ("fit", "clip", "off")

#: What the limit-aware controller sees of the pose (:mod:`mjosc.physics.robots.sensing`).
SENSING_KINDS = ("ground_truth", "odometry")
