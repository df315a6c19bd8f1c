"""Gait metrics (docs/metrics.md), computed by the Rust core from numpy arrays."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _core
from .errors import MetricsError

__all__ = ["ip_r2", "collision_fraction"]


def _arr(name: str, a: Any) -> np.ndarray:
    try:
        arr = np.ascontiguousarray(a, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise MetricsError(f"{name} must be a 1-D array of numbers: {e}") from None
    if arr.ndim != 1:
        raise MetricsError(f"{name} must be 1-D, got shape {arr.shape}")
    return arr


def ip_r2(cop_x: Any, cop_z: Any, force_x: Any, force_z: Any, method: str = "vielemeyer") -> tuple[float, float, float]:
    """Intersection point and R² of GRF lines (docs/metrics.md §2.2-2.4).

    ``cop_x``, ``cop_z``: centre of pressure relative to the CoM (m); ``force_x``,
    ``force_z``: GRF (any unit). ``method``: ``"vielemeyer"`` (estimator A, sum of distances,
    the reference) or ``"lsq"`` (least squares). Returns ``(ip_x, ip_z, r2)`` relative to the CoM.

    >>> ip_x, ip_z, r2 = ip_r2([-0.1, 0.0, 0.1], [-0.9] * 3, [0.1, 0.0, -0.1], [1.2] * 3)
    >>> round(ip_x, 9), round(ip_z, 9), round(r2, 9)
    (0.0, 0.3, 1.0)
    """
    x, z, fx, fz = (_arr(n, a) for n, a in (("cop_x", cop_x), ("cop_z", cop_z), ("force_x", force_x), ("force_z", force_z)))
    ipx, ipz, r2 = _core.ip_r2(x, z, fx, fz, method)
    return (float(ipx), float(ipz), float(r2))


def collision_fraction(force_x: Any, force_z: Any, vel_x: Any, vel_z: Any, weighting: str = "force_times_speed") -> float:
    """Collision fraction CF = Φ/(Θ+Λ) in [0, 1] (docs/metrics.md §3.2) from the total GRF and the
    CoM velocity sampled together. ``weighting``: ``"force_times_speed"`` (default) or ``"uniform"``."""
    fx, fz, vx, vz = (_arr(n, a) for n, a in (("force_x", force_x), ("force_z", force_z), ("vel_x", vel_x), ("vel_z", vel_z)))
    return float(_core.collision_fraction(fx, fz, vx, vz, weighting))
