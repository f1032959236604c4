"""The batched vector env (mjosc.envs.vector) against gymnasium's SyncVectorEnv of the single envs."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import mjosc  # noqa: F401 - registers the ids
from mjosc.errors import MjoscError


def _assert_same_info(batched: dict, synced: dict, where) -> None:
    assert set(batched) == set(synced), (where, set(batched) ^ set(synced))
    for key, value in synced.items():
        mine = batched[key]
        if isinstance(value, dict):  # a dict-valued info key: one array and one mask per field
            _assert_same_info(mine, value, f"{where} {key}")
            continue
        if value.dtype == object:
            assert list(mine) == list(value), (where, key)
        else:
            assert mine.dtype == value.dtype, (where, key)
            np.testing.assert_allclose(mine.astype(float), value.astype(float), rtol=0, atol=1e-9, err_msg=f"{where} {key}")


def _compare(env_id: str, steps: int, **kwargs) -> int:
    """Step both vector envs with the same actions; return how many episodes ended."""
    batched = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
    synced = gym.make_vec(env_id, num_envs=3, vectorization_mode="sync", **kwargs)
    assert batched.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert batched.observation_space == synced.observation_space
    assert batched.action_space == synced.action_space
    obs_b, info_b = batched.reset(seed=3)
    obs_s, info_s = synced.reset(seed=3)
    np.testing.assert_array_equal(obs_b, obs_s)
    _assert_same_info(info_b, info_s, "reset")
    rng, ends = np.random.default_rng(0), 0
    for t in range(steps):
        actions = rng.uniform(-1.2, 1.2, (3, 2)).astype(np.float32)  # some beyond [-1, 1]: saturated
        out_b, out_s = batched.step(actions), synced.step(actions)
        np.testing.assert_allclose(out_b[0], out_s[0], rtol=0, atol=1e-6)  # float32 observations
        for b, s in zip(out_b[1:4], out_s[1:4]):
            assert b.dtype == s.dtype
            np.testing.assert_allclose(b.astype(float), s.astype(float), rtol=0, atol=1e-9, err_msg=f"step {t}")
        _assert_same_info(out_b[4], out_s[4], t)
        ends += int(out_b[2].sum() + out_b[3].sum())
    batched.close()
    synced.close()
    return ends


def test_disk_matches_sync_across_terminations():
    # a generous tolerance ends episodes early: the autoreset step and the next episode are compared too
    ends = _compare("mjosc/RollingDisk-v0", 25, preset="ideal", hold_time=0.0, tol_position=0.6, tol_heading=3.2)
    assert ends >= 1


def test_diffdrive_matches_sync_across_truncations():
    ends = _compare("mjosc/DiffDrive-v0", 20, preset="realistic", latency_periods=0, max_episode_steps=7)
    assert ends >= 6  # each of the 3 sub-envs truncated twice


@pytest.mark.parametrize("latency", [1, 3])
def test_diffdrive_with_command_latency_matches_sync(latency):
    # the realistic preset's latency (1 step) and a longer one: queued commands, at rest after each reset
    ends = _compare("mjosc/DiffDrive-v0", 16, preset="realistic", latency_periods=latency, max_episode_steps=5)
    assert ends >= 6


def test_spaces_are_batched_and_bad_input_is_refused():
    envs = gym.make_vec("mjosc/RollingDisk-v0", num_envs=4, vectorization_mode="vector_entry_point")
    assert envs.observation_space.shape == (4, 8) and envs.action_space.shape == (4, 2)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (4, 8) and obs.dtype == np.float32 and envs.observation_space.contains(obs)
    with pytest.raises(MjoscError, match="actions"):
        envs.step(np.zeros((3, 2)))
    with pytest.raises(MjoscError, match="actions"):
        envs.step(np.full((4, 2), np.nan))
    envs.close()


def test_disabled_autoreset_needs_a_masked_reset():
    envs = gym.make_vec("mjosc/RollingDisk-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        max_episode_steps=2, autoreset_mode=AutoresetMode.DISABLED)
    envs.reset(seed=1)
    envs.step(np.zeros((2, 2)))
    _, _, _, truncated, _ = envs.step(np.zeros((2, 2)))
    assert truncated.all()
    with pytest.raises(MjoscError, match="reset_mask"):
        envs.step(np.zeros((2, 2)))
    obs, info = envs.reset(options={"reset_mask": np.array([True, False])})
    assert info["_time"].tolist() == [True, False] and obs[0, 7] == 0.0
    with pytest.raises(MjoscError, match="reset_mask"):
        envs.step(np.zeros((2, 2)))  # sub-env 1 still waits for its reset
    envs.close()


def test_a_masked_reset_matches_sync_with_dict_valued_infos():
    # DiffDrive-v0 realistic: info["drive_limits"] is a dict, laid out per field with masks, also for a partial reset
    kwargs = dict(preset="realistic", latency_periods=0, max_episode_steps=3)
    batched = gym.make_vec("mjosc/DiffDrive-v0", num_envs=3, vectorization_mode="vector_entry_point",
                           autoreset_mode=AutoresetMode.DISABLED, **kwargs)
    synced = gym.make_vec("mjosc/DiffDrive-v0", num_envs=3, vectorization_mode="sync",
                          vector_kwargs={"autoreset_mode": AutoresetMode.DISABLED}, **kwargs)
    for envs in (batched, synced):
        envs.reset(seed=5)
    actions = np.random.default_rng(1).uniform(-1.0, 1.0, (3, 3, 2))
    for step_actions in actions:
        out_b, out_s = batched.step(step_actions), synced.step(step_actions)
        _assert_same_info(out_b[4], out_s[4], "step")
    mask = np.array([True, False, True])
    obs_b, info_b = batched.reset(options={"reset_mask": mask})
    obs_s, info_s = synced.reset(options={"reset_mask": mask})
    np.testing.assert_allclose(obs_b[mask], obs_s[mask], rtol=0, atol=1e-6)
    _assert_same_info(info_b, info_s, "masked reset")
    assert info_b["drive_limits"]["_track"].tolist() == mask.tolist()
    batched.close()
    synced.close()


def test_diffdrive_ends_episodes_at_its_episode_steps():
    # DiffDrive-v0 has no TimeLimit (the env ends its episodes): the batched env truncates there too
    assert _compare("mjosc/DiffDrive-v0", 14, preset="realistic", latency_periods=0, episode_steps=4) >= 9
    # a success on the env's last step is a truncation, never a termination (RobotEnv.step)
    assert _compare("mjosc/DiffDrive-v0", 5, preset="ideal", episode_steps=2, hold_time=0.0, tol_position=10.0,
                    tol_heading=4.0) >= 6
    envs = gym.make_vec("mjosc/DiffDrive-v0", num_envs=2, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    ends = [envs.step(np.zeros((2, 2)))[3].any() for _ in range(1000)]
    envs.close()
    assert ends.index(True) == 999  # the ideal preset's 1000 steps
