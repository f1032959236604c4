"""What the controller sees of the pose: ground truth, or wheel odometry plus the gyro, with noise and latency.

Off by default (``robot.sensing is None``: the ground-truth pose from the
axle-midpoint sensors).  Set ``robot.sensing = PoseSensing(...)``, call
``robot.reset_sensing(data)`` after placing the robot, then
``robot.measure_pose(data, t)`` once per control period.

Odometry is the TurtleBot3 firmware's: the distance from the wheel encoders
(``robot.travel``), the heading from the integrated chassis gyro (yaw rate plus
a constant bias -- the drift -- and white noise), position advanced along the
period's mid heading (the rate integrated by the trapezoid rule).  Gaussian noise is then added to (x, y, theta), and the
controller receives the measurement taken ``latency_periods`` calls earlier.

Defaults: ``gyro_bias`` 1e-3 rad/s (0.06 deg/s; assumed: a MEMS gyro's residual
bias after the firmware's start-up calibration) and ``gyro_noise`` 1.75e-4
rad/s/sqrt(Hz) (0.01 deg/s/sqrt(Hz), the rate-noise density in the MPU-9250
datasheet, the IMU of the Burger's OpenCR 1.0 board).
"""

from __future__ import annotations

import collections
import math

import numpy as np

from mjosc import checks
from mjosc.errors import MjoscError
from mjosc.physics.names import SENSING_KINDS as KINDS


class PoseSensing:
    """A pose sensor the loop calls each control period.

    Parameters (keyword-only)
    -------------------------
    kind: "ground_truth" (default) or "odometry" (wheel encoders plus the gyro).
    noise_position: standard deviation of Gaussian noise added to x and y (m); default 0.
    noise_heading: standard deviation of Gaussian noise added to theta (rad); default 0.
    latency_periods: the measurement reaches the controller this many calls late; default 0.
    gyro_bias: constant gyro bias (rad/s), odometry only; default 1e-3.
    gyro_noise: gyro white-noise density (rad/s/sqrt(Hz)), odometry only; default 1.75e-4.
    seed: seed of the noise generator; default 0.
    """

    def __init__(self, *, kind: str = "ground_truth", noise_position: float = 0.0, noise_heading: float = 0.0,
                 latency_periods: int = 0, gyro_bias: float = 1e-3, gyro_noise: float = 1.75e-4, seed: int = 0):
        self.kind = checks.choice(kind, KINDS, "kind")
        self.noise_position = checks.nonnegative_number(noise_position, "noise_position")
        self.noise_heading = checks.nonnegative_number(noise_heading, "noise_heading")
        self.latency_periods = checks.whole_number(latency_periods, "latency_periods", minimum=0)
        self.gyro_bias = checks.finite_number(gyro_bias, "gyro_bias")
        self.gyro_noise = checks.nonnegative_number(gyro_noise, "gyro_noise")
        self.seed = checks.whole_number(seed, "seed", minimum=0)
        self.robot = None

    def reset(self, robot, data, t: float = 0.0) -> None:
        """Start from the robot's true pose now (odometry is relative to where it starts)."""
        self.robot = robot
        self._rng = np.random.default_rng(self.seed)
        self._pose = list(robot.read_pose(data))
        self._travel = robot.travel(data) if self.kind == "odometry" else 0.0
        self._t = float(t)
        self._rate = robot.read_yaw_rate(data) + self.gyro_bias
        self._queue = collections.deque()

    def measure(self, data, t: float) -> tuple[float, float, float]:
        """The pose the controller receives at time t (call once per control period)."""
        if self.robot is None:
            raise MjoscError("PoseSensing.measure before reset: call robot.reset_sensing(data) after set_pose")
        pose = self._odometry(data, float(t)) if self.kind == "odometry" else self.robot.read_pose(data)
        if self.noise_position or self.noise_heading:
            noise = self._rng.standard_normal(3) * (self.noise_position, self.noise_position, self.noise_heading)
            pose = (pose[0] + noise[0], pose[1] + noise[1], pose[2] + noise[2])
        self._queue.append(tuple(float(p) for p in pose))
        if len(self._queue) > self.latency_periods + 1:
            self._queue.popleft()
        return self._queue[0]

    def _odometry(self, data, t: float):
        dt = t - self._t
        travel = self.robot.travel(data)
        distance = travel - self._travel
        rate = self.robot.read_yaw_rate(data) + self.gyro_bias
        if dt > 0 and self.gyro_noise:
            rate += self.gyro_noise / math.sqrt(dt) * self._rng.standard_normal()
        x, y, theta = self._pose
        turn = 0.5 * (self._rate + rate) * max(dt, 0.0)  # trapezoid over the period
        mid = theta + 0.5 * turn
        self._pose = [x + distance * math.cos(mid), y + distance * math.sin(mid), theta + turn]
        self._travel, self._t, self._rate = travel, t, rate
        return x + distance * math.cos(mid), y + distance * math.sin(mid), math.remainder(theta + turn, 2 * math.pi)

    def __repr__(self) -> str:
        return (f"PoseSensing(kind={self.kind!r}, noise_position={self.noise_position:g}, "
                f"noise_heading={self.noise_heading:g}, latency_periods={self.latency_periods})")
