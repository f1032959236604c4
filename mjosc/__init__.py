"""mjosc: A. Zuyev's exponential stabilization of nonholonomic systems by oscillating controls.

Design the oscillating feedback (eq. S1 with coefficients from eq. Sigma1),
simulate it exactly on the ideal kinematic model, run it on MuJoCo robots,
render the comparison and compare controllers in Gymnasium environments.

The package's folders are its layers, each importing only from those below it:
``errors``/``checks``/``_io``, ``theory`` (numpy and scipy only), ``unicycle``,
``physics`` (MuJoCo), ``render``, ``envs``/``controllers``, ``benchmark``,
``paper`` and ``cli`` (see docs/architecture.md).
"""

import sys as _sys

# MUJOCO_GL must be chosen before anything imports mujoco's rendering.
from mjosc.render.gl import choose_default_backend as _choose_default_backend

_choose_default_backend()

from mjosc._lazy import lazy_exports as _lazy_exports  # noqa: E402
from mjosc.errors import GainsError, MjoscError, RankConditionError  # noqa: E402
from mjosc.theory import lie, lyapunov, systems  # noqa: E402
from mjosc.theory.systems import DriftlessSystem  # noqa: E402

# The design and simulation (scipy) load on first use, so ``import mjosc`` -- and the
# ``mjosc`` command's start, where Ctrl-C must give one clean line -- stays short.
_LAZY = {
    "brockett_gains": "mjosc.theory.brockett", "brockett_propagate": "mjosc.theory.brockett",
    "brockett_steering": "mjosc.theory.brockett", "Gains": "mjosc.theory.design",
    "solve_gains": "mjosc.theory.design", "OscillatingFeedback": "mjosc.theory.feedback",
    "control_from_gains": "mjosc.theory.feedback", "Trajectory": "mjosc.theory.simulation",
    "simulate": "mjosc.theory.simulation", "SecondOrderFeedback": "mjosc.theory.second_order_feedback",
    "SecondOrderGains": "mjosc.theory.second_order", "solve_second_order_gains": "mjosc.theory.second_order",
}


__getattr__, __dir__ = _lazy_exports(__name__, _LAZY)


# ``mjosc.systems``, ``mjosc.lie`` and ``mjosc.lyapunov`` are public module names; they live in
# mjosc.theory, and ``from mjosc.systems import brockett`` keeps working through these aliases.
for _name, _module in {"systems": systems, "lie": lie, "lyapunov": lyapunov}.items():
    _sys.modules[f"{__name__}.{_name}"] = _module

__version__ = "0.1.0"

__all__ = [
    "DriftlessSystem", "OscillatingFeedback", "simulate", "Trajectory", "Gains", "solve_gains",
    "brockett_gains", "brockett_steering", "brockett_propagate", "control_from_gains",
    "systems", "lie", "lyapunov", "MjoscError", "GainsError", "RankConditionError",
    "SecondOrderFeedback", "SecondOrderGains", "solve_second_order_gains",
]

from mjosc.envs import register_envs as _register_envs  # noqa: E402

_register_envs()  # Gymnasium ids under mjosc/
