"""The unicycle <-> Brockett map (docs/architecture.md, "Unicycle and Brockett"): exact identities."""

import math

import numpy as np
import pytest

from mjosc.unicycle.coords import (
    HeadingUnwrapper,
    brockett_to_pose,
    brockett_to_unicycle_input,
    from_goal_frame,
    pose_to_brockett,
    to_goal_frame,
    unicycle_to_brockett_input,
    wrap_angle,
)
from mjosc.errors import MjoscError

GOALS = [(0.0, 0.0, 0.0), (0.7, -1.3, 2.5)]


@pytest.mark.parametrize("goal", GOALS)
def test_round_trip_pose_brockett_pose(goal):
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(-3, 3, 200), rng.uniform(-3, 3, 200), rng.uniform(-9, 9, 200)])
    back = brockett_to_pose(pose_to_brockett(poses, goal), goal)
    np.testing.assert_allclose(back, poses, atol=1e-12)
    x = rng.normal(size=(50, 3)) * 2
    np.testing.assert_allclose(pose_to_brockett(brockett_to_pose(x, goal), goal), x, atol=1e-12)
    np.testing.assert_allclose(from_goal_frame(to_goal_frame(poses, goal), goal), poses, atol=1e-12)


def test_goal_pose_is_the_origin_and_known_values():
    goal = (0.7, -1.3, 2.5)
    np.testing.assert_allclose(pose_to_brockett(goal, goal), 0.0, atol=1e-15)
    # (x, y, th) = (1, 1, 0.5): x1 = th, x2 = cos + sin, x3 = 2 (sin - cos) - th (cos + sin)
    c, s = math.cos(0.5), math.sin(0.5)
    np.testing.assert_allclose(pose_to_brockett((1, 1, 0.5)), [0.5, c + s, 2 * (s - c) - 0.5 * (c + s)], atol=1e-15)


def test_inputs_round_trip():
    rng = np.random.default_rng(4)
    q = rng.normal(size=(30, 3))
    v, w = rng.normal(size=30), rng.normal(size=30)
    u1, u2 = unicycle_to_brockett_input(q, v, w)
    v2, w2 = brockett_to_unicycle_input(q, u1, u2)
    np.testing.assert_allclose(u1, w, atol=1e-15)
    np.testing.assert_allclose(v2, v, atol=1e-14)
    np.testing.assert_allclose(w2, w, atol=1e-15)


@pytest.mark.parametrize("goal", GOALS)
def test_brockett_ode_identity_along_a_unicycle_trajectory(goal):
    """x1' = u1, x2' = u2, x3' = u1 x2 - u2 x1 along an exact unicycle path (central differences)."""
    t = np.linspace(0.0, 8.0, 80001)
    h = t[1] - t[0]
    # an analytic path in the goal frame; heading = direction of motion (so no slip), unwrapped
    px, py = 1.5 * np.cos(0.7 * t) + 0.3, 0.8 * np.sin(1.1 * t) - 0.2
    dx, dy = -1.05 * np.sin(0.7 * t), 0.88 * np.cos(1.1 * t)
    ddx, ddy = -0.735 * np.cos(0.7 * t), -0.968 * np.sin(1.1 * t)
    v = np.hypot(dx, dy)
    w = (dx * ddy - dy * ddx) / v**2
    q = np.column_stack([px, py, np.unwrap(np.arctan2(dy, dx))])
    world = from_goal_frame(q, goal)
    x = pose_to_brockett(world, goal)
    u1, u2 = unicycle_to_brockett_input(q, v, w)
    dx = (x[2:] - x[:-2]) / (2 * h)
    mid = slice(1, -1)
    assert np.ptp(q[:, 2]) > math.pi  # the heading really turns
    np.testing.assert_allclose(dx[:, 0], u1[mid], rtol=1e-6, atol=2e-5)
    np.testing.assert_allclose(dx[:, 1], u2[mid], rtol=1e-6, atol=2e-5)
    np.testing.assert_allclose(dx[:, 2], u1[mid] * x[mid, 1] - u2[mid] * x[mid, 0], rtol=1e-6, atol=2e-5)


def test_heading_unwrapper_follows_turns_and_wraps_once_relative_to_the_goal():
    un = HeadingUnwrapper(reference=-3.0)
    # first reading 3.0 rad, goal heading -3.0: relative 6.0 wraps to 6.0 - 2 pi
    assert un(3.0) == pytest.approx(-3.0 + 6.0 - 2 * math.pi)
    un = HeadingUnwrapper()
    truth = np.linspace(0.0, 20.0, 400)  # more than three turns
    out = [un(float(wrap_angle(a))) for a in truth]
    np.testing.assert_allclose(out, truth, atol=1e-12)
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)


def test_bad_shapes_and_values_raise():
    with pytest.raises(MjoscError, match="3 components"):
        pose_to_brockett((1.0, 2.0))
    with pytest.raises(MjoscError, match="finite"):
        brockett_to_pose((1.0, float("nan"), 0.0))
    with pytest.raises(MjoscError, match="finite"):
        HeadingUnwrapper()(float("inf"))
