"""The native vector env under Gymnasium's standard vector-wrapper stack, built and read the way a
CleanRL-style PPO script does; and Gymnasium's copy convention (returned arrays are the caller's)."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.wrappers import vector as wrappers

from vppwalker import VppWalkerVectorEnv

KW = dict(max_episode_seconds=0.1, num_threads=1)  # 10-step episodes


def cleanrl_stack(n, mode):
    """``envs`` as CleanRL's ppo_continuous_action builds them (gymnasium >= 1.0), and its
    RecordEpisodeStatistics layer."""
    envs = gym.make_vec("VppWalker-v0", num_envs=n, vectorization_mode="vector_entry_point",
                        autoreset_mode=mode, **KW)
    envs = stats = wrappers.RecordEpisodeStatistics(envs)
    envs = wrappers.ClipAction(envs)
    envs = wrappers.NormalizeObservation(envs)
    envs = wrappers.TransformObservation(envs, lambda obs: np.clip(obs, -10, 10))
    envs = wrappers.NormalizeReward(envs, gamma=0.99)
    envs = wrappers.TransformReward(envs, lambda reward: np.clip(reward, -10, 10))
    return envs, stats


def test_cleanrl_style_loop_reads_the_episode_statistics_of_record_episode_statistics():
    # NEXT_STEP: Gymnasium's observation wrappers refuse SAME_STEP envs.
    n, mode = 3, AutoresetMode.NEXT_STEP
    envs, stats = cleanrl_stack(n, mode)
    # The same envs unwrapped, with the engine's own episode statistics (episode_info=True).
    ref = VppWalkerVectorEnv(num_envs=n, autoreset_mode=mode, episode_info=True, **KW)
    obs, _ = envs.reset(seed=3)
    ref.reset(seed=3)
    rng = np.random.default_rng(0)
    low, high = envs.unwrapped.single_action_space.low, envs.unwrapped.single_action_space.high
    returns, lengths = [], []
    for _ in range(40):
        action = rng.normal(0.0, 1.0, size=(n, 14)).astype(np.float32)  # partly out of bounds
        clipped = np.clip(action, low, high)  # before the step: ClipAction clips in place
        obs, reward, terminations, truncations, infos = envs.step(action)
        _, _, term, trunc, ref_info = ref.step(clipped)
        assert np.array_equal(terminations, term) and np.array_equal(truncations, trunc)
        assert np.isfinite(obs).all() and np.abs(obs).max() <= 10 and np.abs(reward).max() <= 10
        if "episode" in infos:
            done = infos["_episode"]
            assert np.array_equal(done, ref_info["_episode"])
            for i in np.flatnonzero(done):
                returns.append(float(infos["episode"]["r"][i]))
                lengths.append(int(infos["episode"]["l"][i]))
                # The wrapper sums the raw rewards: the engine's episode return and length.
                assert returns[-1] == pytest.approx(ref_info["episode"]["r"][i], rel=1e-12, abs=1e-12)
                assert lengths[-1] == ref_info["episode"]["l"][i]
            # Our keys are still there, next to the wrapper's.
            assert list(infos["reason"][done]) == list(ref_info["reason"][done])
        else:
            assert "episode" not in ref_info
    # 10-step episodes (+ the reset step in NEXT_STEP mode) in 40 steps: 3 or 4 per env.
    assert len(lengths) >= 3 * n and all(1 <= length <= 10 for length in lengths)
    assert list(stats.return_queue) == returns and list(stats.length_queue) == lengths


def test_steps_return_arrays_the_caller_owns_and_views_are_opt_in():
    """Gymnasium's convention (``copy=True``): what a loop appends stays what it saw."""
    for vec, owned in ((VppWalkerVectorEnv(num_envs=2, **KW), True),
                       (VppWalkerVectorEnv(num_envs=2, copy=False, **KW), False)):
        vec.reset(seed=0)
        kept, seen = [], []
        for k in range(4):  # more than ring_size steps
            out = vec.step(np.full((2, 14), 0.05 * k, np.float32))[:4]
            kept.append(out)
            seen.append(tuple(a.copy() for a in out))
        intact = all(np.array_equal(a, b) for out, snap in zip(kept, seen) for a, b in zip(out, snap))
        shared = any(np.shares_memory(a, b) for a, b in zip(kept[0], kept[2]))
        assert intact == owned and shared == (not owned)


def test_sb3_vec_env_returns_fresh_observations_by_default():
    pytest.importorskip("stable_baselines3")
    from vppwalker.sb3 import make_vec_env

    for venv, owned in ((make_vec_env(2, **KW), True), (make_vec_env(2, copy=False, **KW), False)):
        venv.seed(0)
        venv.reset()
        obs = [venv.step(np.zeros((2, 14), np.float32))[0] for _ in range(3)]
        assert np.shares_memory(obs[0], obs[2]) == (not owned)
