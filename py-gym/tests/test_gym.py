"""Gymnasium contract: registration, check_env per action mode, seeding, rendering."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence

import vppwalker
from vppwalker import VppWalkerEnv, VppWalkerVectorEnv


def test_registered_ids_make_the_env():
    env = gym.make("VppWalker-v0")
    assert isinstance(env.unwrapped, VppWalkerEnv)
    env2 = gym.make("vppwalker:VppWalker-v0", action_mode="reflex")
    assert env2.action_space.shape == (12,)
    assert vppwalker.build_profile == "release"


def test_gymnasium_check_env_passes_without_warnings_for_every_action_mode(action_mode):
    env = gym.make("VppWalker-v0", action_mode=action_mode, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []


def test_observation_bounds_are_finite_and_physical():
    env = VppWalkerEnv(delayed_observation=True)
    space = env.observation_space
    assert np.isfinite(space.low).all() and np.isfinite(space.high).all()
    names = env.obs_names
    bounded = {n: (space.low[i], space.high[i]) for i, n in enumerate(names)}
    assert bounded["heel_l_contact"] == (0, 1) and bounded["R_HFL_activation"] == (0, 1)
    assert bounded["delayed_l_stance"] == (0, 1)
    assert bounded["ball_r_fy"][0] == 0 and bounded["L_SOL_force"][0] == 0
    lo, hi = bounded["knee_l_angle"]
    assert np.deg2rad(40) - 0.11 < lo < np.deg2rad(40) and np.deg2rad(185) < hi < np.deg2rad(185) + 0.11
    assert 0.45 < bounded["hip_height"][0] < 0.6
    assert bounded["com_vx"] == (np.finfo(np.float32).min, np.finfo(np.float32).max)
    # Without the joint-range fall check the angles have no bound.
    free = VppWalkerEnv(sim={"fall": {"joint_ranges": False}}).observation_space
    assert free.high[names.index("knee_l_angle")] == np.finfo(np.float32).max


@pytest.mark.parametrize("mode, scale, must_fall", [("residual", 1.0, True), ("stimulation", 0.0, True),
                                                     ("reflex", 1.0, False)])  # random reflex gains still walk
def test_observations_stay_inside_the_bounds_through_falls(mode, scale, must_fall):
    env = VppWalkerEnv(action_mode=mode, delayed_observation=True, max_episode_seconds=1.5)
    rng = np.random.default_rng(0)
    space = env.observation_space
    obs, _ = env.reset(seed=1)
    falls = 0
    for _ in range(400):
        assert space.contains(obs), [n for n, v, lo, hi in zip(env.obs_names, obs, space.low, space.high)
                                     if not lo <= v <= hi]
        a = (env.action_space.sample() * scale).astype(np.float32)
        obs, _, term, trunc, _ = env.step(np.clip(a + rng.normal(0, 0.3, a.shape).astype(np.float32) * scale,
                                                  env.action_space.low, env.action_space.high))
        if term or trunc:
            assert space.contains(obs)
            falls += bool(term)
            obs, _ = env.reset()
    assert falls >= must_fall


def test_observation_layout_is_documented_and_finite():
    env = VppWalkerEnv(delayed_observation=True)
    obs, _ = env.reset(seed=3)
    assert obs.dtype == np.float32
    assert obs.shape == (len(env.obs_names),) == (107,)
    assert env.obs_version == vppwalker.obs_version == 1
    assert env.obs_names[:5] == ["trunk_pitch", "trunk_pitch_rate", "com_vx", "com_vy", "hip_height"]
    assert np.isfinite(obs).all()
    assert abs(obs[2] - 1.3) < 0.1  # initial CoM speed ~1.3 m/s


def test_same_seed_same_episode_and_seeds_differ():
    def run(seed):
        env = VppWalkerEnv()
        out = [env.reset(seed=seed)[0]]
        for k in range(5):
            out.append(env.step(np.full(14, 0.1 * k, np.float32))[0])
        return np.stack(out)

    assert data_equivalence(run(4), run(4), exact=True)
    assert not np.array_equal(run(4), run(5))


def test_time_limit_truncates_with_a_reason():
    env = VppWalkerEnv(max_episode_seconds=0.03)
    env.reset(seed=0)
    for _ in range(2):
        *_, term, trunc, info = env.step(np.zeros(14, np.float32))
        assert not (term or trunc)
    *_, term, trunc, info = env.step(np.zeros(14, np.float32))
    assert trunc and not term and info["reason"] == "time_limit"


def test_stimulation_zero_falls_and_terminates():
    env = VppWalkerEnv(action_mode="stimulation")
    env.reset(seed=0)
    for _ in range(300):
        *_, term, trunc, info = env.step(np.zeros(14, np.float32))
        if term or trunc:
            break
    assert term and info["reason"] in ("joint_range", "pelvis_low", "non_foot_contact")


def test_rgb_array_render_is_an_image():
    # Its speed is a benchmark (py-gym/benches/python_step_bench.py), not an assertion here.
    env = VppWalkerEnv(render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.zeros(14, np.float32))
    img = env.render()
    assert img.shape == (320, 480, 3) and img.dtype == np.uint8
    assert (img != 255).any()


def test_make_vec_uses_the_native_vector_env():
    envs = gym.make_vec("VppWalker-v0", num_envs=3, vectorization_mode="vector_entry_point", action_mode="reflex")
    assert isinstance(envs, VppWalkerVectorEnv)
    assert envs.single_action_space.shape == (12,)
    assert envs.action_space.shape == (3, 12)
    assert isinstance(envs.metadata["autoreset_mode"], gym.vector.AutoresetMode)
    obs, info = envs.reset(seed=0)
    assert obs.shape == (3, 85) and obs.dtype == np.float32
    obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
    assert rew.shape == (3,) and term.dtype == np.bool_ and trunc.dtype == np.bool_
    assert info == {}  # no episode ended, reward terms only on request
    assert set(envs.reward_terms()) >= {"velocity", "alive", "effort"}
    envs2 = gym.make_vec("vppwalker:VppWalker-v0", num_envs=2)
    assert isinstance(envs2, VppWalkerVectorEnv)
