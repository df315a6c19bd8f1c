"""``simulate``: run the reflex walker and get a ``Trajectory`` of numpy arrays."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Mapping, cast

import numpy as np

from . import _core
from . import params as _params
from .errors import ConfigError, MetricsError

__all__ = ["simulate", "Trajectory"]


@dataclass
class Trajectory:
    """Signals sampled every ``record_interval`` (SI units, x forward, y up).

    ``arrays`` holds ``time`` (T,), ``q``/``qd`` (T, 11), ``com``/``com_vel``/``hip`` (T, 2),
    ``contact_pos``/``contact_force`` (T, 8: heel L, ball L, heel R, ball R as x, y),
    ``contact``/``sliding`` (T, 4), ``grf``/``cop`` (T, 4: left x, y, right x, y), ``stance``
    (T, 2), ``activation``/``stimulation``/``fibre_length``/``mtu_force`` (T, 14). ``summary``
    is the engine's gait summary (fell, fall_reason, speed_mps, step_length_m, ...).
    """

    arrays: dict[str, np.ndarray]
    summary: dict[str, Any]
    events: list[tuple[float, int, bool]] = field(default_factory=list)

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            return self.__dict__["arrays"][name]
        except KeyError:
            raise AttributeError(name) from None

    def metrics(self, method: str = "vielemeyer") -> dict[str, Any]:
        """Summary plus the engine's gait analysis (the numbers ``vpp evaluate`` prints): R² and
        the IP (``ip_x``, ``ip_z``, relative to the CoM) pooled over single support with
        estimator A (``method="vielemeyer"``) or least squares (``"lsq"``), collision fraction,
        MoS range, steadiness and heel strikes, from 5 s on (the aperiodic start, docs/model.md
        §8.5, is skipped; a run shorter than 10 s is analysed over its second half). If the
        analysis fails, ``r2_error`` says why."""
        if method not in ("vielemeyer", "lsq"):
            raise MetricsError(f"method = {method!r} must be 'vielemeyer' or 'lsq'")
        out = {k: v for k, v in self.summary.items() if k not in ("analysis", "analysis_error")}
        m = self.summary.get("analysis")
        if m is None:
            out["r2_error"] = self.summary.get("analysis_error", "no analysis")
            return out
        if method == "lsq":
            out.update(r2=m["r2_lsq"], ip_x=m["ip_lsq_x_m"], ip_z=m["ip_lsq_z_m"])
        else:
            out.update(r2=m["r2"], ip_x=m["ip_x_m"], ip_z=m["ip_z_m"])
        for k in ("collision_fraction", "mos_range_m", "steady", "heel_strikes", "window_start_s"):
            out[k] = m[k]
        return out


def simulate(params: "_params.ParamsLike | None" = None, seconds: float = 20.0, terrain: str | Mapping[str, Any] = "flat",
             record_interval: float = 1e-3) -> Trajectory:
    """Simulate the GH2010 reflex walker (no RL) for ``seconds``.

    ``params``: parameter dict / JSON text / file (default GH2010). ``terrain``: ``"flat"`` or
    e.g. ``{"step_down": {"height": 0.04, "at": {"distance": 3.0}}}``.

    >>> import vppwalker
    >>> t = vppwalker.simulate(seconds=0.2)
    >>> t.q.shape[1], bool(t.summary["fell"])
    (11, False)
    """
    pj = None if params is None else json.dumps(_params.load(params))
    if not isinstance(seconds, (int, float)) or isinstance(seconds, bool):
        raise ConfigError(f"seconds = {seconds!r} must be a number")
    tj = json.dumps(terrain) if isinstance(terrain, (str, Mapping)) else None
    if tj is None:
        raise ConfigError(f"terrain = {terrain!r} must be 'flat' or a dict")
    raw, summary = _core.simulate(pj, float(seconds), tj, float(record_interval))
    events = cast("list[tuple[float, int, bool]]", raw.pop("events"))
    arrays = {k: cast(np.ndarray, v) for k, v in raw.items()}
    return Trajectory(arrays=arrays, summary=json.loads(summary), events=events)
