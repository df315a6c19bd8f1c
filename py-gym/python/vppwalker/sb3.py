"""Stable-Baselines3 integration: a native ``VecEnv`` and ``GaitMetricsCallback``.

``make_vec_env(n_envs, **kwargs)`` returns ``VppWalkerVecEnv``: SB3's contract (same-step
reset, ``dones = terminated | truncated``, ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]``, Monitor-style ``infos[i]["episode"]``), stepped in Rust.
"""

from __future__ import annotations

import time
from collections import Counter
from typing import Any, Iterable, Sequence

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv

from . import _core
from ._spec import as_actions, spec_json
from .envs import _body_weight, check_render_mode, render_env, spaces_of, stride_info
from .errors import ConfigError

__all__ = ["VppWalkerVecEnv", "make_vec_env", "same_step_infos", "GaitMetricsCallback"]

_REASONS = _core.end_reason_names()
_GAIT = _core.gait_stat_names()


class VppWalkerVecEnv(VecEnv):
    """N walkers batched in Rust behind SB3's ``VecEnv`` interface.

    Like ``VppWalkerVectorEnv``, ``step`` returns observations (and dones) as views of a ring of
    ``ring_size`` buffer sets Rust writes in place: valid until ``ring_size`` more steps.
    SB3's on-policy loop reads step k's ``_last_obs`` and ``dones`` after step k + 1, so
    ``ring_size`` must be at least 2 (0 = fresh arrays every step). Rewards are a fresh float32
    array (PPO adds the bootstrap value into it in place), ``reset`` returns a fresh array and
    ``infos[i]["terminal_observation"]`` is a copy."""

    def __init__(self, n_envs: int = 1, num_threads: int | None = None, render_mode: str | None = None,
                 max_episode_steps: int | None = None, ring_size: int = 2, **kwargs: Any) -> None:
        check_render_mode(render_mode)
        if not isinstance(ring_size, (int, np.integer)) or isinstance(ring_size, bool) or ring_size == 1 or ring_size < 0:
            raise ConfigError(f"ring_size = {ring_size!r}: SB3 keeps the previous step's observation, "
                              "so it must be 0 (fresh arrays) or >= 2")
        # SB3's VecEnv.__init__ calls get_attr("render_mode"): set the handle first.
        self._core = _core.BatchEnv(spec_json(kwargs, max_episode_steps), int(n_envs), "same_step", num_threads,
                                    int(ring_size))
        self.render_mode = render_mode
        obs_space, act_space = spaces_of(self._core)
        super().__init__(int(n_envs), obs_space, act_space)
        self._act_shape = (self.num_envs, self._core.act_dim)
        self._actions: np.ndarray | None = None
        self._t0 = time.time()
        self._seeded = False
        self._body_weight = _body_weight(self._core)

    def reset(self) -> np.ndarray:
        seeds: list[int | None] = list(self._seeds) if self._seeds else [None] * self.num_envs
        if all(s is None for s in seeds) and not self._seeded:
            base = int(np.random.SeedSequence().generate_state(1, dtype=np.uint64)[0] >> 2)
            seeds = [base + i for i in range(self.num_envs)]
        self._seeded = True
        obs = self._core.reset(seeds=[None if s is None else int(s) for s in seeds])
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        core = self._core
        obs, rew, term, trunc, ended, strides = core.step(as_actions(self._actions, self._act_shape))
        dones = term | trunc
        if ended or strides:
            infos = same_step_infos(term, trunc, core.stride_done(), core.gait(), core.final_obs(), core.reason(),
                                    core.episode_return(), core.episode_length(), self._t0)
        else:
            infos = [{} for _ in range(self.num_envs)]
        return obs, rew.astype(np.float32), dones, infos

    def close(self) -> None:
        pass

    def _indices(self, indices: Any) -> Sequence[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        values = {"render_mode": self.render_mode, "dt": self._core.dt, "obs_names": list(self._core.obs_names())}
        if attr_name not in values:
            raise AttributeError(f"VppWalkerVecEnv sub-envs have no attribute {attr_name!r}")
        return [values[attr_name] for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise AttributeError(f"VppWalkerVecEnv sub-envs are configured at construction; cannot set {attr_name!r}")

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        if method_name == "render":
            return [render_env(self._core, i, self._body_weight) for i in self._indices(indices)]
        raise AttributeError(f"VppWalkerVecEnv sub-envs have no method {method_name!r}")

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [render_env(self._core, i, self._body_weight) for i in range(self.num_envs)]


def same_step_infos(term: np.ndarray, trunc: np.ndarray, stride: np.ndarray, gait: np.ndarray, final_obs: np.ndarray,
                    reason: np.ndarray, episode_return: np.ndarray, episode_length: np.ndarray,
                    t0: float) -> list[dict[str, Any]]:
    """SB3's per-env info dicts of a same-step-autoreset batch step (shared by the native and the
    remote VecEnv): ``stride`` where a stride completed; ``terminal_observation``,
    ``TimeLimit.truncated``, Monitor-style ``episode``, ``reason`` and ``gait`` where an episode
    ended."""
    infos: list[dict[str, Any]] = [{} for _ in range(len(term))]
    for i in np.flatnonzero(stride):
        infos[i]["stride"] = stride_info(gait[i])
    for i in np.flatnonzero(term | trunc):
        infos[i]["terminal_observation"] = final_obs[i].copy()
        infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
        infos[i]["episode"] = {"r": float(episode_return[i]), "l": int(episode_length[i]), "t": round(time.time() - t0, 6)}
        infos[i]["reason"] = _REASONS[int(reason[i])]
        infos[i]["gait"] = dict(zip(_GAIT, gait[i].tolist()))
    return infos


def make_vec_env(n_envs: int = 1, **kwargs: Any) -> VppWalkerVecEnv:
    """A native SB3 VecEnv of ``n_envs`` walkers; keywords as for ``VppWalkerEnv`` plus
    ``num_threads``."""
    return VppWalkerVecEnv(n_envs, **kwargs)


class GaitMetricsCallback(BaseCallback):
    """Logs gait metrics through SB3's logger (TensorBoard-ready) at every rollout end:
    ``gait/stride_r2``, ``gait/stride_cf``, ``gait/ip_height`` and ``gait/stride_mos`` (means
    over the strides completed in the rollout; MoS = anterior-posterior margin of stability at
    touchdown, m), ``gait/speed``, ``gait/step_length`` and ``gait/mos`` (means over the
    episodes that ended), ``gait/episodes`` and ``gait/fall_<reason>`` (fraction of ended
    episodes). A metric with no sample in the rollout is not logged."""

    def __init__(self, verbose: int = 0) -> None:
        super().__init__(verbose)
        self._reset()
        self.history: list[dict[str, float]] = []

    def _reset(self) -> None:
        self._r2: list[float] = []
        self._cf: list[float] = []
        self._ip: list[float] = []
        self._mos: list[float] = []
        self._speed: list[float] = []
        self._step: list[float] = []
        self._ep_mos: list[float] = []
        self._reasons: Counter[str] = Counter()

    def _on_step(self) -> bool:
        infos: Iterable[dict[str, Any]] = self.locals.get("infos", [])
        for info in infos:
            s = info.get("stride")
            if s is not None:
                for buf, key in ((self._r2, "r2"), (self._cf, "cf"), (self._ip, "ip_height"), (self._mos, "mos")):
                    if np.isfinite(s[key]):
                        buf.append(float(s[key]))
            g = info.get("gait")
            if g is not None:
                self._reasons[info.get("reason", "unknown")] += 1
                for buf, key in ((self._speed, "mean_speed"), (self._step, "mean_step_length"),
                                 (self._ep_mos, "mean_mos")):
                    if np.isfinite(g[key]):
                        buf.append(float(g[key]))
        return True

    def _on_rollout_end(self) -> None:
        row: dict[str, float] = {}
        for name, buf in (("stride_r2", self._r2), ("stride_cf", self._cf), ("ip_height", self._ip),
                          ("stride_mos", self._mos), ("speed", self._speed), ("step_length", self._step),
                          ("mos", self._ep_mos)):
            if buf:
                row[name] = float(np.mean(buf))
        n = sum(self._reasons.values())
        row["episodes"] = float(n)
        for reason in _REASONS[1:]:
            if n:
                row[f"fall_{reason}"] = self._reasons[reason] / n
        for k, v in row.items():
            self.logger.record(f"gait/{k}", v)
        row["timesteps"] = float(self.num_timesteps)
        self.history.append(row)
        self._reset()
