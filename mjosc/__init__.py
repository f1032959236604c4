"""mjosc: A. Zuyev's exponential stabilization of nonholonomic systems by oscillating controls.

Design the oscillating feedback (eq. S1 with coefficients from eq. Sigma1),
simulate it exactly on the ideal kinematic model, run it on MuJoCo robots,
render the comparison and compare controllers in Gymnasium environments.
"""

# MUJOCO_GL must be chosen before anything imports mujoco's rendering.
from mjosc._gl import choose_default_backend as _choose_default_backend

_choose_default_backend()

from mjosc import lie, lyapunov, systems  # noqa: E402
from mjosc.design import Gains, brockett_gains, brockett_steering, solve_gains  # noqa: E402
from mjosc.errors import GainsError, MjoscError, RankConditionError  # noqa: E402
from mjosc.feedback import OscillatingFeedback, control_from_gains  # noqa: E402
from mjosc.simulation import Trajectory, brockett_propagate, simulate  # noqa: E402
from mjosc.systems import DriftlessSystem  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "DriftlessSystem", "OscillatingFeedback", "simulate", "Trajectory", "Gains", "solve_gains",
    "brockett_gains", "brockett_steering", "brockett_propagate", "control_from_gains",
    "systems", "lie", "lyapunov", "MjoscError", "GainsError", "RankConditionError",
]

from mjosc.envs import register_envs as _register_envs; _register_envs()  # noqa: E402,E702 - Gymnasium ids under mjosc/
