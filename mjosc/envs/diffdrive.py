"""``mjosc/DiffDrive-v0``: the MuJoCo differential-drive robot (``assets/diffdrive.xml``) as a Gymnasium env."""

from __future__ import annotations

import collections
import dataclasses

import numpy as np

from mjosc import checks
from mjosc.envs.robot import RobotEnv
from mjosc.errors import MjoscError
from mjosc.physics.robots import PoseSensing
from mjosc.unicycle import coords

#: Episode length per preset (steps): 20 s at the ideal 0.02 s, 40 s at the realistic 0.034 s.
EPISODE_STEPS = {"ideal": 1000, "realistic": 1177}


class DiffDriveEnv(RobotEnv):
    """Point stabilization of a two-wheeled differential-drive robot with casters, simulated by MuJoCo.

    (v, w) become the two wheel-rate commands (wheel radius 0.033 m, track
    0.16 m, the TurtleBot3 Burger's).  The ``realistic`` preset is the Burger as
    built (:mod:`mjosc.physics.robots.diffdrive`): wheel rim speed 0.22 m/s
    (|v| + 0.08 |w| <= 0.22), accelerations 2.5 m/s^2 and 3.2 rad/s^2 for the
    commands, a 34 ms command period with one period of command latency; the env
    passes these limits to controllers as ``info["drive_limits"]`` (the oscillating
    controller then plans within them, :class:`mjosc.unicycle.parking.ParkingController`).

    ## Action space
    ``Box(-1, 1, (2,), float32)``, normalized: v = a[0] * v_max, w = a[1] * w_max,
    held for one step; clipped to [-1, 1] and to the robot's limits (either marks
    the step saturated).  v_max, w_max default to the preset's limits, or 5 m/s
    and 6 rad/s where the preset has none (``ideal``).

    ## Observation space, reward, episode end, starts
    As :class:`mjosc.envs.unicycle.UnicycleEnv`; the pose comes from the MJCF
    sensors at the axle midpoint.  A MuJoCo reset after a bad acceleration ends
    the episode as truncated with ``info["diverged"]``.

    ## Timing and episode length
    dt = timestep * frame_skip; frame_skip defaults to round(max(control_dt, 0.02) / timestep):
    the preset's command period where it is longer than 0.02 s.

    | preset | dt | command latency | episode (``episode_steps``) |
    |---|---|---|---|
    | ideal | 40 x 0.5 ms = 0.02 s | 0 | 1000 steps = 20 s |
    | realistic | 17 x 2 ms = 0.034 s | 1 period | 1177 steps = 40.0 s |

    The realistic episode is 40 s: time the limits need (a 1 m start parks in
    about 10 s at 0.22 m/s) with room for re-planning.  The env ends episodes
    itself after ``episode_steps`` (registered without a Gymnasium TimeLimit);
    ``gymnasium.make(..., max_episode_steps=N)`` can still shorten them.
    ``metadata["render_fps"]`` = round(1 / dt).

    ## Info
    As :class:`mjosc.envs.rolling_disk.RollingDiskEnv`: slip, saturation, the twin's state; also
    ``drive_limits`` (dict of :class:`mjosc.unicycle.limits.DiffDriveLimits` fields,
    :func:`mjosc.physics.limit_aware.robot_limits` of the robot, or None for the ideal preset),
    ``latency_periods``.  ``v``, ``w`` and ``saturated`` describe the command that reached the wheels
    this step (the one given ``latency_periods`` steps earlier).

    ## Arguments
    | argument | default | meaning |
    |---|---|---|
    | preset | "ideal" | "ideal" or "realistic" (see :mod:`mjosc.physics.robots.diffdrive`) |
    | chassis | None | "free" or "planar" (None: the preset's default) |
    | frame_skip | None | physics steps per env step |
    | robot_options | None | extra options of :class:`mjosc.physics.robots.DiffDrive` (e.g. friction, mass_scale) |
    | latency_periods | None | command latency in env steps (None: the preset's, 1 realistic, 0 ideal) |
    | sensing | None | None (ground-truth pose) or keyword options of :class:`mjosc.physics.robots.PoseSensing` (noise_position, noise_heading, kind="odometry", ...): the observation's pose; ``info`` keeps the true one and adds ``measured_pose`` |
    | episode_steps | None | episode length in steps (None: the table above) |
    | v_max, w_max, render_mode, render_size, camera, ghost, traces | | as RollingDisk-v0 |
    | goal, start_radius, start_heading, eps, gamma, effort_weight, tol_position, tol_heading, hold_time | | as Unicycle-v0 |
    """

    robot_name = "diffdrive"
    frame_skip_spans_command_period = True

    def __init__(self, *, preset: str = "ideal", chassis: str | None = None, robot_options: dict | None = None,
                 frame_skip: int | None = None, latency_periods: int | None = None, sensing: dict | None = None,
                 episode_steps: int | None = None, **kwargs):
        options = dict(robot_options or {})
        if chassis is not None:
            options["chassis"] = chassis
        if episode_steps is None:
            episode_steps = EPISODE_STEPS.get(preset, EPISODE_STEPS["ideal"])
        super().__init__(preset=preset, robot_options=options, frame_skip=frame_skip, episode_steps=episode_steps,
                         **kwargs)
        latency = self.robot.latency_periods if latency_periods is None else latency_periods
        self.latency_periods = checks.whole_number(latency, "latency_periods", minimum=0)
        self._pending: collections.deque = collections.deque()
        if sensing is not None and not isinstance(sensing, dict):
            raise MjoscError(f"sensing must be None or a dict of PoseSensing options, got {sensing!r}")
        self.robot.sensing = None if sensing is None else PoseSensing(**sensing)
        self.drive_limits = None  # the controllers' drive_limits always carry a rim limit
        if self.robot.wheel_speed_max is not None:
            # imported here: limit_aware brings scipy.optimize (about 1.5 s), which an env without limits never needs
            from mjosc.physics.limit_aware import robot_limits

            # the limits run_closed_loop(limits="fit") plans within
            self.drive_limits = dataclasses.asdict(robot_limits(self.robot))

    def _drive_info(self, extra: dict, steps: int) -> dict:
        """The DiffDrive keys of ``info``; ``steps``: the step count of the state sensed (its time, steps * dt)."""
        extra["drive_limits"] = None if self.drive_limits is None else dict(self.drive_limits)  # the caller's copy
        extra["latency_periods"] = self.latency_periods
        if self.robot.sensing is not None:
            x, y, th = self.robot.measure_pose(self.data, steps * self.dt)
            extra["measured_pose"] = np.array([x, y, self._measured_unwrap(th)])
        return extra

    def _place(self, pose):
        extra = super()._place(pose)
        self._pending = collections.deque([(0.0, 0.0)] * self.latency_periods)  # at rest until the first command
        if self.robot.sensing is not None:
            self.robot.sensing.seed = int(self.np_random.integers(2**31))  # fresh noise per episode
            self.robot.reset_sensing(self.data)
            self._measured_unwrap = coords.HeadingUnwrapper(self.goal[2])
        return self._drive_info(extra, 0)

    def _advance(self, v, w):
        # the command given latency_periods steps ago reaches the wheels now
        self._pending.append((v, w))
        v_now, w_now = self._pending.popleft()
        pose, extra = super()._advance(v_now, w_now)
        return pose, self._drive_info(extra, self._steps + 1)  # the base counts this step after _advance
