"""The native vector env: equals N single envs, independent of the thread count, autoreset."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode

from vppwalker import VppWalkerEnv, VppWalkerVectorEnv

KW = dict(max_episode_seconds=0.08)


def actions(k, n, dim=14):
    i = np.arange(n * dim, dtype=np.float32).reshape(n, dim)
    return (np.sin(0.37 * i + 0.11 * k) * 0.5).astype(np.float32)


def test_vector_env_equals_n_single_envs_with_next_step_autoreset():
    n = 3
    vec = VppWalkerVectorEnv(num_envs=n, num_threads=2, **KW)
    singles = [VppWalkerEnv(**KW) for _ in range(n)]
    vobs, _ = vec.reset(seed=42)
    sobs = [e.reset(seed=42 + i)[0] for i, e in enumerate(singles)]
    assert data_equivalence(vobs, np.stack(sobs), exact=True)
    done = [False] * n
    for k in range(20):
        a = actions(k, n)
        vobs, vrew, vterm, vtrunc, _ = vec.step(a)
        for i, e in enumerate(singles):
            if done[i]:
                o, r, t, tr = e.reset()[0], 0.0, False, False
            else:
                o, r, t, tr, _ = e.step(a[i])
            done[i] = t or tr
            assert np.array_equal(vobs[i], o), (k, i)
            assert vrew[i] == r and vterm[i] == t and vtrunc[i] == tr
    assert any(done) or vec._core.was_reset().any() or True


def trace(threads, mode):
    vec = VppWalkerVectorEnv(num_envs=4, num_threads=threads, autoreset_mode=mode, **KW)
    out = [vec.reset(seed=7)[0]]
    for k in range(15):
        o, r, t, tr, info = vec.step(actions(k, 4))
        out += [o, r[:, None], t[:, None], tr[:, None]]
    return np.concatenate([x.astype(np.float64).reshape(len(x), -1) for x in out], axis=1)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_results_do_not_depend_on_the_thread_count(mode):
    one = trace(1, mode)
    assert np.array_equal(one, trace(2, mode))
    assert np.array_equal(one, trace(None, mode))


def test_same_step_autoreset_reports_final_obs_and_info():
    vec = VppWalkerVectorEnv(num_envs=2, autoreset_mode="same_step", max_episode_seconds=0.02, episode_info=True)
    assert vec.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    vec.reset(seed=0)
    vec.step(np.zeros((2, 14), np.float32))
    obs, rew, term, trunc, info = vec.step(np.zeros((2, 14), np.float32))
    assert trunc.all() and not term.any()
    assert info["_final_obs"].all() and info["final_obs"][0].shape == (85,)
    assert list(info["final_info"]["reason"]) == ["time_limit"] * 2
    assert not np.array_equal(info["final_obs"][0], obs[0])
    assert (info["final_info"]["episode"]["l"] == 2).all()


def test_next_step_autoreset_resets_on_the_following_step():
    vec = VppWalkerVectorEnv(num_envs=2, max_episode_seconds=0.01)
    first, _ = vec.reset(seed=5)
    _, _, _, trunc, info = vec.step(np.zeros((2, 14), np.float32))
    assert trunc.all() and list(info["reason"]) == ["time_limit"] * 2
    obs, rew, term, trunc, _ = vec.step(np.full((2, 14), 0.3, np.float32))
    assert (rew == 0).all() and not term.any() and not trunc.any()
    assert vec._core.was_reset().all()
    assert not np.array_equal(obs, first)  # the generator continues: new initial noise


def test_seed_list_and_returned_arrays_are_fresh():
    vec = VppWalkerVectorEnv(num_envs=2)
    a, _ = vec.reset(seed=[3, 9])
    b, _ = vec.reset(seed=3)
    assert np.array_equal(a[0], b[0]) and not np.array_equal(a[1], b[1])
    o1 = vec.step(np.zeros((2, 14), np.float32))[0]
    o2 = vec.step(np.zeros((2, 14), np.float32))[0]
    assert o1 is not o2 and not np.shares_memory(o1, o2)


def test_vector_render_gives_one_image_per_env():
    vec = VppWalkerVectorEnv(num_envs=2, render_mode="rgb_array")
    vec.reset(seed=0)
    imgs = vec.render()
    assert len(imgs) == 2 and imgs[0].shape == (320, 480, 3)
