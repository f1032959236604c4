"""What the three mjosc environments share: spaces, reward, termination, starts.

A subclass supplies the motion (``_place`` puts the robot at a start pose,
``_advance`` applies one constant (v, w) for ``dt`` seconds and returns the new
world pose, heading continuous) and, optionally, a frame for ``render``.
Everything a user or a controller sees is computed here from that pose, so the
kinematic and the MuJoCo environments have exactly one shape.
"""

from __future__ import annotations

import abc
import math

import gymnasium as gym
import numpy as np

from mjosc.checks import finite_number as _finite
from mjosc.checks import nonnegative_number as _nonnegative
from mjosc.checks import pose as _pose
from mjosc.checks import positive_number as _positive
from mjosc.checks import whole_number as _whole
from mjosc.errors import MjoscError
from mjosc.unicycle import coords
from mjosc.unicycle.tolerance import position_heading_errors

#: Observation layout (index -> meaning); the class docstrings show it as a table.
OBSERVATION_NAMES = (
    "x_goal",  # position along the goal heading, m
    "y_goal",  # position across the goal heading, m
    "cos_theta",  # heading relative to the goal
    "sin_theta",
    "brockett_x1",  # Brockett coordinates, mjosc.unicycle.coords (x1 = unwrapped relative heading)
    "brockett_x2",
    "brockett_x3",
    "phase",  # (t mod eps) / eps in [0, 1)
)


_BELOW_ONE = math.nextafter(1.0, 0.0)  # the largest phase


def phase_of_steps(steps: int, dt: float, eps: float) -> float:
    """(t mod eps) / eps at t = steps * dt, from the step count so rounding never lands on 1 (unchecked floats)."""
    ratio = steps * dt / eps
    return float(min(max(ratio - math.floor(ratio + 1e-9), 0.0), _BELOW_ONE))


def _action_pair(action) -> tuple[float, float]:
    """(a_v, a_w) of an action, checked: 2 finite numbers (a float array of shape (2,) on one tolist)."""
    if type(action) is np.ndarray and action.shape == (2,) and action.dtype.char in "fd":
        a_v, a_w = action.tolist()  # float() of each entry, in one call
    else:
        flat = np.asarray(action, dtype=float).reshape(-1)
        if flat.shape != (2,):
            raise MjoscError(f"action must be 2 finite numbers (v, w) scaled to [-1, 1], got {flat!r}")
        a_v, a_w = float(flat[0]), float(flat[1])
    if not (math.isfinite(a_v) and math.isfinite(a_w)):
        raise MjoscError("action must be 2 finite numbers (v, w) scaled to [-1, 1], "
                         f"got {np.asarray(action, dtype=float).reshape(-1)!r}")
    return a_v, a_w


def arc_step(pose, v: float, w: float, dt: float) -> np.ndarray:
    """Exact unicycle motion for constant (v, w) over dt (a circular arc or a line)."""
    x, y, th = pose
    return np.array(_arc(float(x), float(y), float(th), float(v), float(w), float(dt)))


def _arc(x: float, y: float, th: float, v: float, w: float, dt: float) -> tuple[float, float, float]:
    """Unchecked scalar core of :func:`arc_step`.

    The chord has length v dt sin(phi)/phi along the mid heading th + phi, with
    phi = w dt / 2 (sin(phi)/phi -> 1 as w -> 0, exact in floating point there).
    """
    phi = 0.5 * w * dt
    chord = v * dt * (math.sin(phi) / phi if phi != 0.0 else 1.0)
    mid = th + phi
    return x + chord * math.cos(mid), y + chord * math.sin(mid), th + w * dt


class NonholonomicEnv(gym.Env, abc.ABC):
    """Base class; see :class:`mjosc.envs.unicycle.UnicycleEnv` for the documented contract."""

    #: render_fps = 1 / dt at the class's default dt (Unicycle-v0: 0.05 s); an instance with
    #: another dt carries its own whole number, round(1 / dt).
    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        *,
        dt: float,
        v_max: float,
        w_max: float,
        goal=(0.0, 0.0, 0.0),
        start_radius=(0.5, 1.0),
        start_heading: float = math.pi,
        eps: float = 1.0,
        gamma: float = 1.0,
        effort_weight: float = 0.01,
        tol_position: float = 0.05,
        tol_heading: float = 0.05,
        hold_time: float = 0.5,
        episode_steps: int | None = None,
        render_mode: str | None = None,
    ):
        self.dt = _positive(dt, "dt")
        self.v_max = _positive(v_max, "v_max")
        self.w_max = _positive(w_max, "w_max")
        self._action_scale = (self.v_max, self.w_max)  # info["action_scale"]: one immutable tuple
        self.goal = _pose(goal, "goal")
        self._goal = tuple(float(g) for g in self.goal)  # the hot path works on floats
        self._goal_cos, self._goal_sin = math.cos(self._goal[2]), math.sin(self._goal[2])
        radius = np.asarray(start_radius, dtype=float).reshape(-1)
        if radius.shape != (2,) or not np.all(np.isfinite(radius)) or not 0 <= radius[0] <= radius[1]:
            raise MjoscError(f"start_radius must be (r_min, r_max) with 0 <= r_min <= r_max, got {start_radius!r}")
        self.start_radius = (float(radius[0]), float(radius[1]))
        self.start_heading = _finite(start_heading, "start_heading")
        if not 0 <= self.start_heading <= math.pi:
            raise MjoscError(f"start_heading must lie in [0, pi] (a half-range in rad), got {start_heading!r}")
        self.eps = _positive(eps, "eps")
        self.gamma = _positive(gamma, "gamma")
        self.effort_weight = _finite(effort_weight, "effort_weight")
        if self.effort_weight < 0:
            raise MjoscError(f"effort_weight must be >= 0, got {effort_weight!r}")
        self.tol_position = _positive(tol_position, "tol_position")
        self.tol_heading = _positive(tol_heading, "tol_heading")
        self.hold_time = _nonnegative(hold_time, "hold_time")
        # the env's own episode length (None: only Gymnasium's TimeLimit ends episodes)
        self.episode_steps = None if episode_steps is None else _whole(episode_steps, "episode_steps", minimum=1)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise MjoscError(
                f"render_mode {render_mode!r} is not supported; use one of {self.metadata['render_modes']} or None"
            )
        self.render_mode = render_mode
        # Gymnasium's MuJoCo convention: render_fps follows dt (instance copy, class stays untouched);
        # a whole number, as video writers expect.
        self.metadata = {**type(self).metadata, "render_fps": max(1, round(1.0 / self.dt))}

        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        high = np.array([np.inf, np.inf, 1.0, 1.0, np.inf, np.inf, np.inf, 1.0], dtype=np.float32)
        low = np.array([-np.inf, -np.inf, -1.0, -1.0, -np.inf, -np.inf, -np.inf, 0.0], dtype=np.float32)
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)

        self._steps = 0
        self._held = 0.0
        self._pose = self.goal.copy()
        self._path: list[np.ndarray] = []
        self._last_info: dict = {}

    # -- subclass hooks -------------------------------------------------
    @abc.abstractmethod
    def _place(self, pose: np.ndarray) -> dict:
        """Put the robot at a world pose at rest; return extra info (``sensed_pose``: the pose read back)."""

    @abc.abstractmethod
    def _advance(self, v: float, w: float) -> tuple[np.ndarray, dict]:
        """Apply (v, w) for dt; return (world pose with continuous heading, extra info).

        Extra keys the base consumes: ``v_applied``, ``w_applied`` (after the
        robot's own clipping), ``robot_saturated`` and ``diverged`` (the
        simulation failed: the episode is truncated).
        """

    # -- helpers --------------------------------------------------------
    @property
    def time(self) -> float:
        return self._steps * self.dt

    def phase(self) -> float:
        """(t mod eps) / eps, computed from the step count so rounding never lands on 1."""
        return phase_of_steps(self._steps, self.dt, self.eps)

    def pose_error(self, pose_goal: np.ndarray) -> float:
        """sqrt(x^2 + y^2 + wrap(theta)^2) in the goal frame: one number for display only.

        It adds metres and radians; success and ``in_tolerance`` use the position and
        heading errors separately (:mod:`mjosc.unicycle.tolerance`).
        """
        position, heading = position_heading_errors(float(pose_goal[0]), float(pose_goal[1]), float(pose_goal[2]))
        return math.sqrt(position * position + heading * heading)

    def draw_start(self) -> np.ndarray:
        """A world pose in the annulus start_radius around the goal (uniform in area),
        heading uniform within +/- start_heading of the goal's."""
        r0, r1 = self.start_radius
        r = math.sqrt(self.np_random.uniform(r0 * r0, r1 * r1))
        bearing = self.np_random.uniform(-math.pi, math.pi)
        heading = self.np_random.uniform(-self.start_heading, self.start_heading)
        return coords.from_goal_frame((r * math.cos(bearing), r * math.sin(bearing), heading), self.goal)

    def _goal_frame_brockett(self, x: float, y: float, th: float) -> tuple:
        """(x_goal, y_goal, theta_goal, x1, x2, x3, cos theta_goal, sin theta_goal) of a world pose on floats,
        unchecked (the goal was checked in __init__): coords.rotate_to_goal, along_across and
        brockett_components written out, the same arithmetic."""
        gx, gy, gth = self._goal
        c, s = self._goal_cos, self._goal_sin
        dx, dy = x - gx, y - gy
        xg, yg, thg = c * dx + s * dy, c * dy - s * dx, th - gth
        cos_th, sin_th = math.cos(thg), math.sin(thg)
        along = xg * cos_th + yg * sin_th
        return xg, yg, thg, thg, along, 2.0 * (xg * sin_th - yg * cos_th) - thg * along, cos_th, sin_th

    def _goal_frame_observation(self, pose, phase: float) -> tuple[np.ndarray, tuple]:
        """(observation, (x_goal, y_goal, theta_goal, x1, x2, x3)) of a world pose, unchecked."""
        x, y, th = pose.tolist() if type(pose) is np.ndarray else (float(p) for p in pose)
        xg, yg, thg, x1, x2, x3, cos_th, sin_th = self._goal_frame_brockett(x, y, th)
        obs = np.array([xg, yg, cos_th, sin_th, x1, x2, x3, phase], dtype=np.float32)
        return obs, (xg, yg, thg, x1, x2, x3)

    def _observe(self, pose: np.ndarray, extra: dict, *, v: float = 0.0, w: float = 0.0, v_cmd: float = 0.0,
                 w_cmd: float = 0.0, saturated: bool = False):
        # unchecked scalar maps: the pose came from _place/_advance, the goal was checked in __init__;
        # v, w, v_cmd, w_cmd are floats and saturated a bool (step makes them so)
        phase = self.phase()
        obs, (xg, yg, thg, x1, x2, x3) = self._goal_frame_observation(pose, phase)
        measured = extra.get("measured_pose")
        if measured is not None:  # the agent sees its sensors' pose; info and success keep the true one
            obs = self._goal_frame_observation(measured, phase)[0]
        position, heading = position_heading_errors(xg, yg, thg)
        info = {
            "time": self._steps * self.dt,
            "dt": self.dt,
            "eps": self.eps,
            "action_scale": self._action_scale,
            "pose": pose.copy(),
            "pose_goal": np.array([xg, yg, thg]),
            "brockett": np.array([x1, x2, x3]),
            "position_error": position,
            "heading_error": heading,
            "pose_error": math.sqrt(position * position + heading * heading),
            "V": 0.5 * self.gamma * (x1 * x1 + x2 * x2 + x3 * x3),
            "v": v,
            "w": w,
            "v_command": v_cmd,
            "w_command": w_cmd,
            "saturated": saturated,
            "in_tolerance": position <= self.tol_position and heading <= self.tol_heading,
        }
        info.update(extra)
        self._last_info = info
        return obs, info

    # -- Gymnasium API --------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        start = options.get("start")
        if start is None:
            start = self.draw_start()
        start = _pose(start, "options['start']").copy()
        # wrap once into (-pi, pi] relative to the goal heading: the Brockett map then follows it continuously
        start[2] = self.goal[2] + coords.wrap_angle(start[2] - self.goal[2])
        self._steps = 0
        self._held = 0.0
        extra = self._place(start)
        pose = np.asarray(extra.pop("sensed_pose", start), dtype=float)  # a robot reports what its sensors read
        self._pose = pose
        self._path = [pose.copy()]
        return self._observe(pose, extra)

    def step(self, action):
        a_v, a_w = _action_pair(action)
        c_v, c_w = min(max(a_v, -1.0), 1.0), min(max(a_w, -1.0), 1.0)
        saturated = c_v != a_v or c_w != a_w
        v_max, w_max, dt = self.v_max, self.w_max, self.dt
        v, w = c_v * v_max, c_w * w_max
        pose, extra = self._advance(v, w)
        # a MuJoCo robot may clip again at its own actuator limits
        v, w = extra.pop("v_applied", v), extra.pop("w_applied", w)
        if extra.pop("robot_saturated", False):  # popped always: never left in info
            saturated = True
        self._steps += 1
        self._pose = pose
        self._path.append(pose)  # never changed in place: the info gets a copy
        obs, info = self._observe(pose, extra, v=v, w=w, v_cmd=a_v * v_max, w_cmd=a_w * w_max, saturated=saturated)
        reward = -(info["V"] + self.effort_weight * (v * v + w * w)) * dt
        inside = info["in_tolerance"]
        self._held = self._held + dt if inside else 0.0
        # a failed simulation (MuJoCo reset itself) ends the episode, never as a success
        truncated = bool(extra.get("diverged", False)) or (self.episode_steps is not None
                                                           and self._steps >= self.episode_steps)
        terminated = inside and self._held >= self.hold_time - 1e-9 and not truncated
        return obs, float(reward), terminated, truncated, info
