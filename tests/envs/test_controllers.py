"""Controllers on the environments: this paper's feedback and the classical baselines converge."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import mjosc  # noqa: F401 - registers the environments
from mjosc.controllers import CONTROLLERS, make_controller
from mjosc.controllers.base import chained_state
from mjosc.errors import MjoscError

STANDARD_STARTS = [(1.0, 1.0, 0.5), (0.0, 0.5, 0.0), (-0.8, 0.3, 1.0)]


def run(env, controller, start, *, steps=None):
    """Run until terminated (or truncated); return the list of infos and whether it terminated."""
    obs, info = env.reset(options={"start": start})
    controller.reset(obs, info)
    infos = [info]
    for _ in range(steps or 10**9):
        obs, _, terminated, truncated, info = env.step(controller.act(obs, info))
        infos.append(info)
        if terminated or truncated:
            return infos, terminated
    return infos, False


@pytest.mark.parametrize("start", STANDARD_STARTS)
def test_oscillating_reaches_the_goal_on_the_unicycle(start):
    env = gym.make("mjosc/Unicycle-v0")
    infos, terminated = run(env, make_controller("oscillating"), start)
    assert terminated and infos[-1]["time"] <= 3.0
    # eps = gamma = 1: one exact interval maps x to (1 - gamma eps) x = 0; with the
    # step-wise constant (v, w) (midpoint rule, dt = 0.05) the residue is O(dt^2):
    # measured 3-4.5 % of |x| per interval
    x0 = np.linalg.norm(infos[0]["brockett"])
    x1 = np.linalg.norm(infos[20]["brockett"])  # t = eps
    x2 = np.linalg.norm(infos[40]["brockett"])
    assert x1 < 0.06 * x0 and x2 < 0.06 * x1


def test_oscillating_one_interval_contracts_by_one_minus_gamma_eps():
    env = gym.make("mjosc/Unicycle-v0", max_episode_steps=20)
    infos, _ = run(env, make_controller("oscillating", gamma=0.5), (1.0, 1.0, 0.5))
    x0, x1 = infos[0]["brockett"], infos[20]["brockett"]
    np.testing.assert_allclose(x1, 0.5 * x0, atol=0.02 * np.linalg.norm(x0))


def test_oscillating_classical_mode_converges():
    env = gym.make("mjosc/Unicycle-v0")
    infos, terminated = run(env, make_controller("oscillating", mode="classical"), (1.0, 1.0, 0.5))
    assert terminated


def test_oscillating_reaches_the_goal_on_the_rolling_disk():
    env = gym.make("mjosc/RollingDisk-v0")
    for start in STANDARD_STARTS[:2]:
        infos, terminated = run(env, make_controller("oscillating"), start)
        assert terminated and infos[-1]["time"] <= 4.0, start
        assert not any(i["diverged"] for i in infos[1:])
        slip = np.array([i["lateral_slip"] for i in infos])
        assert np.sqrt(np.mean(slip**2)) < 5e-3  # ideal preset: the no-slip constraint holds
    env.close()


@pytest.mark.parametrize("name", ["polar", "homogeneous"])
def test_exponential_baselines_reach_the_goal_on_the_unicycle(name):
    env = gym.make("mjosc/Unicycle-v0")
    infos, terminated = run(env, make_controller(name), STANDARD_STARTS[0])
    assert terminated, infos[-1]["pose_error"]


def test_homogeneous_is_rho_exponential():
    # rho-exponential: the homogeneous norm drops by a steady factor per unit time;
    # from 5 s to 15 s it falls by far more than the smooth law manages (below)
    env = gym.make("mjosc/Unicycle-v0", max_episode_steps=300, tol_position=1e-9, tol_heading=1e-9)
    infos, _ = run(env, make_controller("homogeneous"), STANDARD_STARTS[0])

    def rho(i):
        z = chained_state(np.r_[0, 0, 0, 0, i["brockett"], 0])
        return (z[0] ** 4 + z[1] ** 4 + z[2] ** 2) ** 0.25

    assert rho(infos[300]) < 0.05 * rho(infos[100])


def test_pomet_converges_slowly_with_a_decreasing_lyapunov_function():
    ctrl = make_controller("pomet")
    env = gym.make("mjosc/Unicycle-v0", max_episode_steps=1200, tol_position=1e-9, tol_heading=1e-9)
    infos, _ = run(env, ctrl, STANDARD_STARTS[0])

    def lyapunov(info):
        z = chained_state(np.r_[0, 0, 0, 0, info["brockett"], 0])
        big_w = z[1] + ctrl.c * z[2] * math.cos(ctrl.omega * info["time"])
        return 0.5 * (z[0] ** 2 + big_w**2 + z[2] ** 2)

    values = np.array([lyapunov(i) for i in infos])
    # V(t, z) of the design decreases from one period (2 pi / omega) to the next;
    # within a step it may grow only by the step-hold error (measured <= 0.12 %)
    period = round(2 * math.pi / ctrl.omega / infos[0]["dt"])
    assert np.all(np.diff(values[::period]) < 0)
    assert np.all(np.diff(values) <= 5e-3 * values[:-1])
    errors = np.array([i["pose_error"] for i in infos])
    assert errors[-1] < 0.1 * errors[0]  # 60 s: converged to within 10 % ...
    assert errors[-1] > 0.01  # ... but only slowly: asymptotic, not exponential


def test_controllers_return_the_unclipped_normalized_command():
    obs = np.array([1.0, 1.0, math.cos(0.5), math.sin(0.5), 0, 0, 0, 0], dtype=np.float32)
    env = gym.make("mjosc/Unicycle-v0")
    o, info = env.reset(options={"start": (1.0, 1.0, 0.5)})
    action = make_controller("polar").act(o, info)
    assert np.abs(action).max() == pytest.approx(1.0)  # polar slows down along its arc instead
    ctrl = make_controller("oscillating")
    ctrl.reset(o, info)
    a = ctrl.act(o, info)
    assert a.shape == (2,) and np.all(np.isfinite(a))
    with pytest.raises(MjoscError, match="action_scale"):
        make_controller("polar").act(obs, {})


@pytest.mark.parametrize("name,params", [("polar", {"k_beta": 1.0}), ("pomet", {"k1": -1.0}),
                                         ("homogeneous", {"omega": 0.0}), ("oscillating", {"gamma": 0.0}),
                                         ("oscillating", {"mode": "fast"}), ("polar", {"speed": 1.0})])
def test_bad_gains_raise(name, params):
    with pytest.raises(MjoscError):
        make_controller(name, **params)


@pytest.mark.parametrize("given,robot", [({"k_rho": 5.0}, "a robot with drive limits"),
                                         ({"k_alpha": 5.0}, "a robot without drive limits")])
def test_polar_gains_are_checked_with_the_defaults_of_both_robot_kinds_at_construction(given, robot):
    # reset fills the gains not given from LIMITED_GAINS (drive limits) or DEFAULT_GAINS: k_rho = 5 was
    # accepted here and failed at the first reset on a limited robot, mid-run
    with pytest.raises(MjoscError, match=f"k_alpha > k_rho; .* on {robot}"):
        make_controller("polar", **given)
    controller = make_controller("polar", k_rho=1.0)  # valid with both sets: so is every reset
    for limits in (None, {"track": 0.16, "wheel_speed_max": 0.22}):
        controller.reset(np.array([1.0, 1.0, 1.0, 0.0, 0, 0, 0, 0]), {"drive_limits": limits})
        assert controller.k_rho == 1.0


def test_unknown_controller_lists_the_valid_ones():
    with pytest.raises(MjoscError, match="oscillating, polar, pomet, homogeneous, astolfi, ppo"):
        make_controller("lqr")
    assert list(CONTROLLERS) == ["oscillating", "polar", "pomet", "homogeneous", "astolfi", "ppo"]


def test_missing_ppo_policy_says_how_to_get_one(tmp_path):
    with pytest.raises(MjoscError, match="train_ppo.py"):
        make_controller("ppo", policy=tmp_path / "none.zip")
