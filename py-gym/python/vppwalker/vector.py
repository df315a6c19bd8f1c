"""``VppWalkerVectorEnv``: the native Rust-batched ``gymnasium.vector.VectorEnv``.

``gym.make_vec("VppWalker-v0", num_envs=N, vectorization_mode="vector_entry_point")`` builds
it. Env i is seeded with ``seed + i``; the step runs in Rust with the GIL released, over
rayon when ``num_threads`` is not 1; results do not depend on the thread count.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core
from ._spec import F32, as_actions, spec_json
from .envs import _body_weight, check_render_mode, render_env, spaces_of
from .errors import ConfigError

__all__ = ["VppWalkerVectorEnv"]

_REASONS = _core.end_reason_names()
_TERMS = _core.reward_term_names()
_GAIT = _core.gait_stat_names()
_MODES = {
    AutoresetMode.NEXT_STEP: "next_step",
    AutoresetMode.SAME_STEP: "same_step",
    AutoresetMode.DISABLED: "disabled",
}


def _mode(m: Any) -> AutoresetMode:
    if isinstance(m, AutoresetMode):
        return m
    for k in AutoresetMode:
        if isinstance(m, str) and m.lower().replace("_", "") in (k.value.lower(), k.name.lower().replace("_", "")):
            return k
    raise ConfigError(f"autoreset_mode = {m!r} must be an AutoresetMode or one of 'next_step', 'same_step', 'disabled'")


class VppWalkerVectorEnv(VectorEnv):
    """N walkers batched in Rust. Keywords as for ``VppWalkerEnv``, plus ``num_envs``,
    ``autoreset_mode`` (``AutoresetMode`` or name; default NEXT_STEP), ``num_threads`` (None =
    all cores, 1 = sequential; small batches always step sequentially), ``info_terms`` (put
    the reward terms into ``info`` every step; default False, see ``reward_terms()``),
    ``copy`` and ``ring_size``.

    **Returned arrays are views.** ``step`` returns obs, rewards, terminated and truncated as
    numpy arrays that Rust writes in place, from a ring of ``ring_size`` (default 2) sets used
    in turn: the arrays of a step stay valid until ``ring_size`` more calls of ``step``, then
    they are overwritten (the same array objects come back). Keeping the previous step's
    observation, as PPO does, is safe with the default; to keep observations longer, copy
    them or pass ``copy=True`` (fresh arrays every step, like ``SyncVectorEnv(copy=True)``).
    ``reset`` always returns a fresh array. Writing into a returned array is allowed and is
    discarded when its set is reused.

    ``info`` is a dict of arrays with ``_key`` masks, empty on steps where no episode ends:
    ``reason``, ``episode`` ({"r", "l"}) and ``gait`` (``vppwalker._core.gait_stat_names()``,
    including the margin of stability) where an episode ended, in SAME_STEP mode as
    ``final_info`` next to ``final_obs``; with ``info_terms=True`` also ``reward_terms``.

    >>> import gymnasium as gym, vppwalker
    >>> envs = gym.make_vec("VppWalker-v0", num_envs=2, vectorization_mode="vector_entry_point")
    >>> obs, info = envs.reset(seed=1)
    >>> obs.shape
    (2, 85)
    """

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        autoreset_mode: Any = AutoresetMode.NEXT_STEP,
        num_threads: int | None = None,
        render_mode: str | None = None,
        info_terms: bool = False,
        copy: bool = False,
        ring_size: int = 2,
        **kwargs: Any,
    ) -> None:
        check_render_mode(render_mode)
        mode = _mode(autoreset_mode)
        if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, bool):
            raise ConfigError(f"num_envs = {num_envs!r} must be an int")
        if not isinstance(ring_size, (int, np.integer)) or isinstance(ring_size, bool) or ring_size < 1:
            raise ConfigError(f"ring_size = {ring_size!r} must be an int >= 1 (copy=True for fresh arrays)")
        self._core = _core.BatchEnv(spec_json(kwargs, max_episode_steps), int(num_envs), _MODES[mode], num_threads,
                                    0 if copy else int(ring_size))
        self.num_envs = int(num_envs)
        self.single_observation_space, self.single_action_space = spaces_of(self._core)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = render_mode
        self.dt: float = self._core.dt
        self.metadata = {"autoreset_mode": mode, "render_modes": ["rgb_array"], "render_fps": int(round(1 / self.dt))}
        self.obs_names: list[str] = list(self._core.obs_names())
        self.obs_version: int = self._core.obs_version
        self._mode = mode
        self._info_terms = info_terms
        self._act_shape = (self.num_envs, self._core.act_dim)
        self._body_weight = _body_weight(self._core)
        self._seeded = False

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        if isinstance(seed, Sequence):
            if len(seed) != self.num_envs:
                raise ConfigError(f"{len(seed)} seeds given for {self.num_envs} envs")
            super().reset(seed=None)
            obs = self._core.reset(seeds=[None if s is None else int(s) for s in seed])
            self._seeded = True
            return obs, {}
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            seed = int(self.np_random.integers(0, 2**62))
        if seed is not None:
            self._seeded = True
        return self._core.reset(seed=None if seed is None else int(seed)), {}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every env; the arrays returned are views valid for ``ring_size`` more steps
        (class doc). The hot path builds nothing when no episode ends and ``info_terms`` is
        off: shape, contiguity and finiteness of a float32 array are checked in Rust."""
        if type(actions) is not np.ndarray or actions.dtype is not F32:
            actions = as_actions(actions, self._act_shape)
        obs, rew, term, trunc, ended, _ = self._core.step(actions)
        if not ended and not self._info_terms:
            return obs, rew, term, trunc, {}
        return obs, rew, term, trunc, self._step_info(term, trunc, ended)

    def reward_terms(self) -> dict[str, np.ndarray]:
        """The unweighted reward terms of the last step, one (num_envs,) view per term (same
        lifetime as that step's observations)."""
        terms = self._core.terms()
        return {k: terms[:, j] for j, k in enumerate(_TERMS)}

    def _step_info(self, term: np.ndarray, trunc: np.ndarray, ended: int) -> dict[str, Any]:
        core = self._core
        info: dict[str, Any] = {}
        if self._info_terms:
            info["reward_terms"] = self.reward_terms()
            info["_reward_terms"] = np.ones(self.num_envs, dtype=bool)
        if ended:
            done = term | trunc
            ended_info = self._ended_info(done)
            if self._mode == AutoresetMode.SAME_STEP:
                final = core.final_obs()
                fo = np.empty(self.num_envs, dtype=object)
                for i in range(self.num_envs):
                    fo[i] = final[i] if done[i] else None
                info["final_obs"], info["_final_obs"] = fo, done.copy()
                info["final_info"], info["_final_info"] = ended_info, done.copy()
            else:
                info.update(ended_info)
        return info

    def _ended_info(self, done: np.ndarray) -> dict[str, Any]:
        core = self._core
        reasons = np.array([_REASONS[c] for c in core.reason()], dtype=object)
        gait = core.gait()
        return {
            "reason": reasons,
            "_reason": done.copy(),
            "episode": {"r": core.episode_return(), "l": core.episode_length().astype(np.int64)},
            "_episode": done.copy(),
            "gait": {k: gait[:, j] for j, k in enumerate(_GAIT)},
            "_gait": done.copy(),
        }

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode != "rgb_array":
            return None
        return tuple(render_env(self._core, i, self._body_weight) for i in range(self.num_envs))
