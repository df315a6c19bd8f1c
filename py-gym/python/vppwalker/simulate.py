"""``simulate``: run the reflex walker and get a ``Trajectory`` of numpy arrays."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from . import _core
from . import metrics as _metrics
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
        """Summary plus R² / IP over single-support samples (the stance foot's GRF and CoP
        relative to the CoM, pooled over the last half of the run) and the collision fraction
        of the total GRF and CoM velocity over the same window."""
        out = dict(self.summary)
        a = self.arrays
        n = len(a["time"])
        if n < 3:
            return out
        w = slice(n // 2, n)
        grf, cop, com = a["grf"][w], a["cop"][w], a["com"][w]
        left, right = grf[:, 1] > 1.0, grf[:, 3] > 1.0
        xs, zs, fxs, fzs = [], [], [], []
        for side, mask in ((0, left & ~right), (2, right & ~left)):
            xs.append(cop[mask, side] - com[mask, 0])
            zs.append(cop[mask, side + 1] - com[mask, 1])
            fxs.append(grf[mask, side])
            fzs.append(grf[mask, side + 1])
        try:
            ipx, ipz, r2 = _metrics.ip_r2(np.concatenate(xs), np.concatenate(zs), np.concatenate(fxs), np.concatenate(fzs), method)
            out.update(ip_x=ipx, ip_z=ipz, r2=r2)
        except MetricsError as e:
            out["r2_error"] = str(e)
        total = grf[:, [0, 1]] + grf[:, [2, 3]]
        try:
            out["collision_fraction"] = _metrics.collision_fraction(total[:, 0], total[:, 1], a["com_vel"][w, 0], a["com_vel"][w, 1])
        except MetricsError as e:
            out["collision_fraction_error"] = str(e)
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
    arrays, summary = _core.simulate(pj, float(seconds), tj, float(record_interval))
    events = arrays.pop("events")
    return Trajectory(arrays=arrays, summary=json.loads(summary), events=events)
