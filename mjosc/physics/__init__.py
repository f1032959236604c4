"""MuJoCo physics: the robots, the closed-loop engine (one robot or a batch), its records and metrics.

The names below load on first use, so the pure-numpy parts (``mjosc.physics.metrics``,
``mjosc.physics.timing``) import without MuJoCo.
"""

from mjosc._lazy import lazy_exports as _lazy_exports

_LAZY = {
    "METRIC_KEYS": "mjosc.physics.metrics", "RunRecord": "mjosc.physics.record",
    "run_closed_loop": "mjosc.physics.closed_loop", "run_closed_loops": "mjosc.physics.closed_loop",
    "PRESETS": "mjosc.physics.robots", "ROBOTS": "mjosc.physics.robots", "Robot": "mjosc.physics.robots",
    "make_robot": "mjosc.physics.robots",
}


__getattr__, __dir__ = _lazy_exports(__name__, _LAZY)

__all__ = sorted(_LAZY)
