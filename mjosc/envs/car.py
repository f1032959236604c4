"""``mjosc/Car-v0``: the MuJoCo car (``assets/car/``) parking at a goal pose, as a Gymnasium env."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np

from mjosc import checks
from mjosc.envs.base import arc_step, phase_of_steps
from mjosc.errors import MjoscError
from mjosc.physics.robots import make_robot
from mjosc.physics.stepping import advance, diverged, mujoco_warnings_to
from mjosc.theory.systems import car_to_chained
from mjosc.unicycle import coords

#: Observation layout (index -> meaning).
CAR_OBSERVATION_NAMES = ("x_goal", "y_goal", "cos_theta", "sin_theta", "steer", "phase")
DEFAULT_V_MAX = 5.0


class CarEnv(gym.Env):
    """Point stabilization ("parking") of the MuJoCo car, a rear-axle bicycle model.

    The car needs a degree-2 Lie bracket ([f1, [f1, f2]]) to move sideways, so this
    paper's first-order design does not apply: its degree-2 extension does
    (docs/second_order.md; controller ``oscillating``), against classical chained-form
    laws (``astolfi``).

    ## Action space
    ``Box(-1, 1, (2,), float32)``, normalized: rear-axle speed v = a[0] * v_max and
    steering angle phi = a[1] * steer_max (the steering servo is a position loop),
    held for one step; clipped to [-1, 1] and then to the car's limits (either clip
    marks the step as saturated).

    ## Observation space
    ``Box((6,), float32)``: goal-frame x, y (rear-axle midpoint, m), cos and sin of
    the heading relative to the goal, the steering angle phi (rad), and the phase
    (t mod eps) / eps.  ``info["state"]`` is the goal-frame (x, y, theta, phi) and
    ``info["chained"]`` its chained-form coordinates z (None outside the chart
    |theta| < pi/2).  Read from the MJCF sensors only.

    ## Reward, episode end, starts
    reward = -(|q|^2 / 2 + effort_weight (v^2 + w^2)) dt, q the goal-frame state and w
    the yaw rate.  ``terminated`` once the pose error sqrt(x^2 + y^2 + wrap(theta)^2)
    has stayed within ``tolerance`` for ``hold_time``; ``truncated`` when MuJoCo
    resets the simulation (``info["diverged"]``).  Starts: uniform in the annulus
    ``start_radius`` around the goal, heading within +-``start_heading`` of the
    goal's, steering straight; or ``reset(options={"start": (x, y, theta[, phi])})``.

    ## Timing
    dt = timestep * frame_skip; frame_skip defaults to round(0.02 / timestep) (40 x
    0.5 ms for ``ideal``, 10 x 2 ms for ``realistic``).  ``metadata["render_fps"]`` =
    round(1 / dt) (an int).  ``max_episode_steps`` = 750 (15 s) through ``gymnasium.make``.

    ## Info
    ``time``, ``dt``, ``eps``, ``gamma``, ``action_scale`` (v_max, steer_max), ``pose``
    (world), ``pose_goal``, ``state``, ``chained``, ``pose_error``, ``v``, ``w`` (yaw
    rate), ``steer``, ``saturated``, ``in_tolerance``, ``lateral_slip``,
    ``longitudinal_slip``, ``twin_pose``, ``twin_deviation`` (the kinematic car driven
    by the same applied (v, phi) from the same start, exact arcs), ``diverged``,
    ``preset``, ``wheelbase``, ``system`` ("kinematic_car").

    ## Arguments
    | argument | default | meaning |
    |---|---|---|
    | preset | "ideal" | "ideal" (stiff, high-friction contact) or "realistic" (friction 1, limits) |
    | frame_skip | None | physics steps per env step (None: round(0.02 / timestep)) |
    | robot_options | None | keyword options of :class:`mjosc.physics.robots.car.Car` |
    | v_max | None | speed scale (None: the preset's limit, else 5 m/s) |
    | goal | (0, 0, 0) | goal pose (x, y, theta) |
    | start_radius | (0.2, 0.5) | start distance range (m) |
    | start_heading | 0.5 | start heading half-range (rad), < pi/2 |
    | eps | 2.0 | sampling interval of the phase clock (s) |
    | gamma | None | V = gamma abs(z)^2 / 2 for the oscillating law (None: 0.5 / eps) |
    | effort_weight | 0.01 | weight of v^2 + w^2 in the reward |
    | tolerance, hold_time | 0.05, 0.5 | success: pose error within tolerance for hold_time (s) |
    | render_mode | None | None or "rgb_array" |
    | render_size | (480, 480) | frame width, height |
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, *, preset: str = "ideal", frame_skip: int | None = None, robot_options: dict | None = None,
                 v_max: float | None = None, goal=(0.0, 0.0, 0.0), start_radius=(0.2, 0.5),
                 start_heading: float = 0.5, eps: float = 2.0, gamma: float | None = None,
                 effort_weight: float = 0.01, tolerance: float = 0.05, hold_time: float = 0.5,
                 render_mode: str | None = None, render_size=(480, 480)):
        self.robot = make_robot("car", preset=preset, **(robot_options or {}))
        self.preset = self.robot.preset
        skip = round(0.02 / self.robot.timestep) if frame_skip is None else frame_skip
        self.frame_skip = checks.whole_number(skip, "frame_skip", minimum=1)
        self.dt = self.frame_skip * self.robot.timestep
        scale = v_max if v_max is not None else (self.robot.v_max or DEFAULT_V_MAX)
        self.v_max = checks.positive_number(scale, "v_max")
        self.steer_max = self.robot.steer_max
        self.goal = checks.pose(goal, "goal")
        self._configure(start_radius, start_heading, eps, gamma, effort_weight, tolerance, hold_time)
        if render_mode is not None:
            checks.choice(render_mode, self.metadata["render_modes"], "render_mode")
        self.render_mode, self.render_size = render_mode, tuple(render_size)
        self.metadata = {**type(self).metadata, "render_fps": max(1, int(round(1.0 / self.dt)))}
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        high = np.array([np.inf, np.inf, 1.0, 1.0, math.pi / 2, 1.0], dtype=np.float32)
        low = np.array([-np.inf, -np.inf, -1.0, -1.0, -math.pi / 2, 0.0], dtype=np.float32)
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self.data = self.robot.make_data()
        self._renderer = None
        self._steps, self._held, self._messages = 0, 0.0, []

    def _configure(self, start_radius, start_heading, eps, gamma, effort_weight, tolerance, hold_time):
        radius = np.asarray(start_radius, dtype=float).reshape(-1)
        if radius.shape != (2,) or not np.all(np.isfinite(radius)) or not 0 <= radius[0] <= radius[1]:
            raise MjoscError(f"start_radius must be (r_min, r_max) with 0 <= r_min <= r_max, got {start_radius!r}")
        self.start_radius = (float(radius[0]), float(radius[1]))
        self.start_heading = checks.nonnegative_number(start_heading, "start_heading")
        if self.start_heading >= math.pi / 2:
            raise MjoscError(f"start_heading must be < pi/2 (the car's chained chart), got {start_heading!r}")
        self.eps = checks.positive_number(eps, "eps")
        self.gamma = 0.5 / self.eps if gamma is None else checks.positive_number(gamma, "gamma")
        self.effort_weight = checks.nonnegative_number(effort_weight, "effort_weight")
        self.tolerance = checks.positive_number(tolerance, "tolerance")
        self.hold_time = checks.nonnegative_number(hold_time, "hold_time")

    # -- state and observation --------------------------------------------------

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        """(world pose (3,), goal-frame state (4,)) from the sensors."""
        pose = np.array(self.robot.read_pose(self.data))
        pose_goal = coords.to_goal_frame(pose, self.goal)
        pose_goal[2] = coords.wrap_angle(pose_goal[2])
        return pose, np.append(pose_goal, self.robot.read_steer(self.data))

    def phase(self) -> float:
        return phase_of_steps(self._steps, self.dt, self.eps)

    def _observe(self, extra: dict):
        pose, state = self._state()
        error = math.sqrt(state[0] ** 2 + state[1] ** 2 + state[2] ** 2)
        inside = abs(state[2]) < math.pi / 2 and abs(state[3]) < math.pi / 2
        lateral, longitudinal = self.robot.slip(self.data)
        info = {
            "time": self._steps * self.dt, "dt": self.dt, "eps": self.eps, "gamma": self.gamma,
            "action_scale": (self.v_max, self.steer_max), "pose": pose, "pose_goal": state[:3].copy(),
            "state": state, "chained": car_to_chained(state, self.robot.wheelbase) if inside else None,
            "pose_error": error, "in_tolerance": error <= self.tolerance, "lateral_slip": lateral,
            "longitudinal_slip": longitudinal, "twin_pose": self._twin.copy(),
            "twin_deviation": float(np.hypot(*(pose[:2] - self._twin[:2]))), "preset": self.robot.preset,
            "wheelbase": self.robot.wheelbase, "system": "kinematic_car", "steer": float(state[3]),
        }
        info.update(extra)
        obs = np.array([state[0], state[1], math.cos(state[2]), math.sin(state[2]), state[3], self.phase()],
                       dtype=np.float32)
        return obs, info

    # -- Gymnasium API ------------------------------------------------------------

    def _draw_start(self) -> np.ndarray:
        r0, r1 = self.start_radius
        r = math.sqrt(self.np_random.uniform(r0 * r0, r1 * r1))
        bearing = self.np_random.uniform(-math.pi, math.pi)
        heading = self.np_random.uniform(-self.start_heading, self.start_heading)
        world = coords.from_goal_frame((r * math.cos(bearing), r * math.sin(bearing), heading), self.goal)
        return np.append(world, 0.0)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        start = (options or {}).get("start")
        start = self._draw_start() if start is None else np.asarray(start, dtype=float)
        if start.shape == (3,):
            start = np.append(start, 0.0)
        start = checks.finite_vector(start, 4, "options['start']", what="x, y, theta[, phi]")
        self._steps, self._held, self._messages = 0, 0.0, []
        mujoco.mj_resetData(self.robot.model, self.data)
        self.robot.set_state(self.data, start)
        self._twin = np.array(self.robot.read_pose(self.data))
        return self._observe({"v": 0.0, "w": 0.0, "saturated": False, "diverged": False})

    def step(self, action):
        action = np.asarray(action, dtype=float).reshape(-1)
        if action.shape != (2,) or not np.all(np.isfinite(action)):
            raise MjoscError(f"action must be 2 finite numbers (v, phi) scaled to [-1, 1], got {action!r}")
        clipped = np.clip(action, -1.0, 1.0)
        v, phi, robot_saturated = self.robot.command(self.data, clipped[0] * self.v_max, clipped[1] * self.steer_max)
        with mujoco_warnings_to(self._messages):
            advance(self.robot.model, self.data, self.frame_skip)
        failed = bool(diverged(self.data.warning.number))
        w = v * math.tan(phi) / self.robot.wheelbase
        self._twin = arc_step(self._twin, v, w, self.dt)
        self._steps += 1
        saturated = bool(np.any(clipped != action)) or robot_saturated
        obs, info = self._observe({"v": v, "w": w, "saturated": saturated, "diverged": failed})
        state = info["state"]
        reward = -(0.5 * float(state @ state) + self.effort_weight * (v * v + w * w)) * self.dt
        self._held = self._held + self.dt if info["in_tolerance"] else 0.0
        terminated = info["in_tolerance"] and self._held >= self.hold_time - 1e-9 and not failed
        return obs, float(reward), bool(terminated), failed, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            from mjosc.render.video import RunRenderer

            self._renderer = RunRenderer(self.robot, size=self.render_size, camera="track", traces=False)
        return self._renderer.frame(self.data.qpos.copy(), self._twin, None, None, self.goal).copy()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
