"""SB3 contract: check_env per action mode, the native VecEnv's semantics, a short PPO run."""

import warnings

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.vec_env import VecCheckNan  # noqa: E402

import vppwalker  # noqa: E402
from vppwalker.sb3 import GaitMetricsCallback, VppWalkerVecEnv, make_vec_env  # noqa: E402


def test_sb3_check_env_passes_for_every_action_mode(action_mode):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(vppwalker.VppWalkerEnv(action_mode=action_mode), warn=True)
    # A ResourceWarning here is the garbage collector closing a file another test left
    # open (pytest-xdist runs tests in any order); it says nothing about check_env.
    messages = [str(w.message) for w in caught if not issubclass(w.category, ResourceWarning)]
    if action_mode == "stimulation":
        # Stimulations live in [0, 1]; SB3 recommends [-1, 1] for every Box.
        assert len(messages) == 1 and "symmetric and normalized Box action space" in messages[0]
    else:
        assert messages == []


def test_vec_env_same_step_reset_with_terminal_observation():
    venv = make_vec_env(2, max_episode_seconds=0.02, num_threads=1)
    assert isinstance(venv, VppWalkerVecEnv) and venv.num_envs == 2
    venv.seed(11)
    obs = venv.reset()
    assert obs.shape == (2, 85)
    obs, rew, dones, infos = venv.step(np.zeros((2, 14), np.float32))
    assert not dones.any() and rew.dtype == np.float32
    obs, rew, dones, infos = venv.step(np.zeros((2, 14), np.float32))
    assert dones.all()
    for i in range(2):
        assert infos[i]["terminal_observation"].shape == (85,)
        assert infos[i]["TimeLimit.truncated"] is True
        assert infos[i]["episode"]["l"] == 2
        assert not np.array_equal(infos[i]["terminal_observation"], obs[i])
    # Seeds apply at the next reset: same seed, same first observation.
    venv.seed(11)
    again = venv.reset()
    venv.seed(11)
    assert np.array_equal(again, venv.reset())
    assert venv.get_attr("render_mode") == [None, None]
    assert venv.env_is_wrapped(object) == [False, False]


def test_short_ppo_run_logs_gait_metrics(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure

    venv = VecCheckNan(make_vec_env(4, max_episode_seconds=2.0), raise_exception=True)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=1, device="cpu", seed=0, verbose=0)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    cb = GaitMetricsCallback()
    model.learn(total_timesteps=3072, callback=cb)
    assert len(cb.history) == 3
    # 200-step episodes, 256 steps per env and rollout: every rollout ends at least one episode
    # per env; the callback counts each ended episode once, as SB3's Monitor-style buffer does.
    assert all(row["episodes/count"] >= 4 for row in cb.history), cb.history
    assert min(sum(row["episodes/count"] for row in cb.history), 100) == len(model.ep_info_buffer)
    for row in cb.history:
        # Falls and truncations (time limit, divergence) are logged apart and share out the
        # ended episodes; 2 s episodes of the default gait end by the time limit, not a fall.
        shares = {k: v for k, v in row.items() if k.startswith(("episodes/fall_", "episodes/truncated_"))}
        assert sum(v for k, v in shares.items() if k != "episodes/fall_rate") == pytest.approx(1.0), row
        assert row["episodes/fall_rate"] == pytest.approx(
            sum(v for k, v in shares.items() if k.startswith("episodes/fall_") and k != "episodes/fall_rate")), row
    logged = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    assert "episodes/count" in logged and "episodes/truncated_time_limit" in logged
    assert not any(k.startswith("gait/fall_") for k in logged), logged
    assert any(k.startswith("gait/stride_r2") for k in logged), logged
    assert "gait/stride_mos" in logged and "gait/mos" in logged, logged
    mos = [row["stride_mos"] for row in cb.history if "stride_mos" in row]
    # Metres, leg-length scale (the default gait has about -0.16 m, as the offline analysis).
    assert mos and all(np.isfinite(mos)) and all(-2.0 < m < 2.0 for m in mos), mos
    assert "rollout/ep_rew_mean" in logged
