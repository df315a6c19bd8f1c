"""With ``copy=False`` step outputs are views of a ring of buffers Rust writes in place: what
they alias, how long they stay valid, that they carry the same values as fresh copies (the
default), and that SB3 is not hurt."""

import numpy as np
import pytest

from vppwalker import VppWalkerEnv, VppWalkerVectorEnv, _core
from vppwalker.errors import ConfigError

KW = dict(max_episode_seconds=0.05)
VIEWS = {"copy": False}


def reset_pair(seed, a=None, b=None):
    """Two 2-env vector envs with keywords ``a`` and ``b`` (default: views, and fresh copies as
    the reference), reset with the same seed."""
    envs = [VppWalkerVectorEnv(num_envs=2, **(kw if kw is not None else dflt), **KW)
            for kw, dflt in ((a, VIEWS), (b, {}))]
    for e in envs:
        e.reset(seed=seed)
    return envs


def actions(k, n, dim=14):
    i = np.arange(n * dim, dtype=np.float32).reshape(n, dim)
    return (np.sin(0.37 * i + 0.11 * k) * 0.5).astype(np.float32)


@pytest.mark.parametrize("ring", [2, 3])
def test_step_outputs_are_reused_views_that_live_for_ring_size_steps(ring):
    vec = VppWalkerVectorEnv(num_envs=3, ring_size=ring, **VIEWS, **KW)
    vec.reset(seed=1)
    outs = [vec.step(actions(k, 3))[:4] for k in range(ring + 1)]
    kept = [tuple(a.copy() for a in out) for out in outs]
    for k in range(1, ring):
        # Still valid after ring - 1 more steps: different memory, unchanged values.
        for a, b, c in zip(outs[0], outs[k], kept[0]):
            assert not np.shares_memory(a, b)
            assert np.array_equal(a, c)
    # The ring-th step after writes into the same arrays again.
    for a, b in zip(outs[0], outs[ring]):
        assert a is b and np.shares_memory(a, b)
    assert np.array_equal(outs[ring][0], kept[ring][0])


def test_views_carry_the_same_values_as_copy_mode_including_autoresets():
    n = 3
    views = VppWalkerVectorEnv(num_envs=n, **VIEWS, **KW)
    copies = VppWalkerVectorEnv(num_envs=n, **KW)
    assert views._core.ring_size == 2 and copies._core.ring_size == 0
    a0, _ = views.reset(seed=9)
    b0, _ = copies.reset(seed=9)
    assert np.array_equal(a0, b0)
    prev = None
    ended = 0
    for k in range(14):  # two episodes of 5 steps plus the next-step resets
        a, b = views.step(actions(k, n)), copies.step(actions(k, n))
        for x, y in zip(a[:4], b[:4]):
            assert x.dtype == y.dtype and np.array_equal(x, y), k
        ended += int(a[3].any())
        if prev is not None:
            assert not any(np.shares_memory(x, y) for x, y in zip(prev, b[:4]))
        prev = b[:4]
    assert ended >= 2


def test_reset_returns_a_fresh_array_that_steps_do_not_touch():
    vec = VppWalkerVectorEnv(num_envs=2, **VIEWS, **KW)
    first, _ = vec.reset(seed=4)
    kept = first.copy()
    for k in range(3):
        obs = vec.step(actions(k, 2))[0]
        assert not np.shares_memory(first, obs)
    assert np.array_equal(first, kept)


def test_writing_into_a_returned_array_does_not_leak_into_the_next_steps():
    vec, ref = reset_pair(2)
    for k in range(4):
        obs, rew, *_ = vec.step(actions(k, 2))
        assert np.array_equal(obs, ref.step(actions(k, 2))[0])
        obs[:] = np.nan  # a user normalising in place
        rew += 100.0


def test_a_reshaped_ring_array_is_replaced_not_written_out_of_shape():
    vec, ref = reset_pair(3)
    obs = vec.step(actions(0, 2))[0]
    ref.step(actions(0, 2))
    obs.shape = (obs.size,)
    for k in range(1, 4):
        out = vec.step(actions(k, 2))[0]
        assert out.shape == (2, 85)
        assert np.array_equal(out, ref.step(actions(k, 2))[0])


def test_strided_float32_actions_are_accepted():
    vec, ref = reset_pair(5, a={})
    wide = np.zeros((2, 28), np.float32)
    wide[:, ::2] = actions(0, 2)
    assert np.array_equal(vec.step(wide[:, ::2])[0], ref.step(actions(0, 2))[0])


def test_default_info_is_empty_until_an_episode_ends_and_terms_come_on_request():
    vec, with_terms = reset_pair(0, b={"info_terms": True})
    for k in range(5):
        *_, trunc, info = vec.step(actions(k, 2))
        *_, info_t = with_terms.step(actions(k, 2))
        terms = vec.reward_terms()
        assert set(terms) == set(_core.REWARD_TERMS)
        for name, col in info_t["reward_terms"].items():
            assert np.array_equal(col, terms[name])
        if not trunc.any():
            assert info == {}
    assert trunc.all() and list(info["reason"]) == ["time_limit"] * 2
    assert "mean_mos" in info["gait"] and "stride_mos" in info["gait"]


def test_single_env_returns_fresh_arrays():
    env = VppWalkerEnv(**KW)
    o0, _ = env.reset(seed=0)
    o1 = env.step(np.zeros(14, np.float32))[0]
    o2 = env.step(np.zeros(14, np.float32))[0]
    o3 = env.step(np.zeros(14, np.float32))[0]
    assert not any(np.shares_memory(a, b) for a in (o0, o1, o2) for b in (o1, o2, o3) if a is not b)


def test_bad_ring_sizes_are_config_errors():
    with pytest.raises(ConfigError, match="ring_size"):
        VppWalkerVectorEnv(num_envs=2, ring_size=0)
    with pytest.raises(ConfigError, match="ring_size"):
        _core.BatchEnv(_core.default_spec_json(), 2, "next_step", 1, 65)


def test_sb3_rollout_buffer_holds_the_observations_the_env_returned():
    """PPO stores ``_last_obs`` of step k and copies it into the rollout buffer after step
    k + 1: with a single reused buffer that row would already hold step k + 1's observation."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from vppwalker.sb3 import make_vec_env

    class Record(VecEnvWrapper):
        """Keeps a copy of everything the env hands out, passes the views on untouched."""

        def __init__(self, venv):
            super().__init__(venv)
            self.obs, self.dones = [], []

        def reset(self):
            obs = self.venv.reset()
            self.obs.append(obs.copy())
            return obs

        def step_wait(self):
            obs, rew, dones, infos = self.venv.step_wait()
            self.obs.append(obs.copy())
            self.dones.append(dones.copy())
            return obs, rew, dones, infos

    n, steps = 2, 32
    env = Record(make_vec_env(n, max_episode_seconds=0.12, num_threads=1, **VIEWS))
    model = PPO("MlpPolicy", env, n_steps=steps, batch_size=steps * n, n_epochs=1, device="cpu", seed=0)
    # One rollout and one update; the update reads the buffer but leaves its rows as stored.
    model.learn(total_timesteps=steps * n)
    buf = model.rollout_buffer
    recorded = np.stack(env.obs[:steps])  # (steps, envs, obs)
    # The update flattened the buffer env-major (SB3's swap_and_flatten).
    assert buf.observations.shape == (steps * n, 85)
    assert np.array_equal(buf.observations, recorded.swapaxes(0, 1).reshape(steps * n, 85))
    starts = np.stack([np.ones(n, bool)] + env.dones[: steps - 1]).astype(np.float32)
    assert np.array_equal(buf.episode_starts, starts)
    assert np.stack(env.dones).any()  # episodes ended inside the rollout
    with pytest.raises(ConfigError, match="ring_size"):
        make_vec_env(2, ring_size=1)
