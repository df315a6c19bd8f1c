"""VppWalker: the Geyer & Herr (2010) neuromuscular walker for RL and gait research.

``import vppwalker`` registers ``VppWalker-v0`` with Gymnasium (``gym.make("VppWalker-v0")``;
without the import use ``gym.make("vppwalker:VppWalker-v0")``). The native vector env is
``gym.make_vec("VppWalker-v0", num_envs=N, vectorization_mode="vector_entry_point")``; SB3
users call ``vppwalker.sb3.make_vec_env``.
"""

from __future__ import annotations

import gymnasium as _gym

from . import _core, metrics, params
from ._core import __version__, build_profile, obs_version
from .envs import VppWalkerEnv
from .errors import (
    ActionError,
    ActionTypeError,
    ConfigError,
    InternalError,
    MetricsError,
    ParameterError,
    ProtocolError,
    VppWalkerError,
)
from .simulate import Trajectory, simulate
from .vector import VppWalkerVectorEnv

__all__ = [
    "__version__",
    "build_profile",
    "obs_version",
    "VppWalkerEnv",
    "VppWalkerVectorEnv",
    "simulate",
    "Trajectory",
    "metrics",
    "params",
    "VppWalkerError",
    "ConfigError",
    "ParameterError",
    "ActionError",
    "ActionTypeError",
    "ProtocolError",
    "MetricsError",
    "InternalError",
]

if "VppWalker-v0" not in _gym.registry:
    _gym.register(
        id="VppWalker-v0",
        entry_point="vppwalker.envs:VppWalkerEnv",
        vector_entry_point="vppwalker.vector:VppWalkerVectorEnv",
        # The env truncates itself at max_episode_seconds (default 20 s = 2000 steps).
        max_episode_steps=None,
    )
