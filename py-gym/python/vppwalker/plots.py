"""The paper's figures and a gait animation, drawn headless with matplotlib (Agg).

* :func:`ip_plot` — Fig. 2: single-support GRF vectors from the CoP in the CoM-centred,
  gravity-aligned frame, with the intersection point (IP) and R².
* :func:`stance_plot` — Fig. 3: CoP relative to the CoM, CoM height and the GRF over one stance.
* :func:`fig4` — Fig. 4: max step-down and collision fraction against R².
* :func:`animate` — stick figure with GRF lines converging to the IP, to GIF (and MP4 when an
  ffmpeg plugin for imageio is installed).

Needs ``matplotlib`` (and ``imageio`` for :func:`animate`).
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from typing import Any, Sequence, cast

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from . import params as _params  # noqa: E402
from .simulate import Trajectory  # noqa: E402

__all__ = ["ip_plot", "stance_plot", "fig4", "convergence", "animate", "save", "skeleton", "IP_R2"]

IP_R2 = 0.6
"""R² above which a gait counts as having an intersection point (the shaded region of Fig. 4)."""

_LOADED = 1.0  # N; a leg with more vertical GRF than this is in contact (as Trajectory.metrics)
_LEFT_C, _RIGHT_C, _GRF_C = "tab:blue", "tab:red", "tab:green"


def save(fig: Figure, path: "str | os.PathLike[str]", dpi: int = 100) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix; parents created) and close it."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=dpi)
    plt.close(fig)
    return p


def _analysis_window(traj: Trajectory) -> slice:
    """The samples :meth:`Trajectory.metrics` pools (the last half of the run)."""
    n = len(traj.time)
    return slice(n // 2, n)


def _single_support(traj: Trajectory, window: slice) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """CoP relative to the CoM (x, z) and GRF (fx, fz) of the stance foot at single-support
    samples in ``window``, both legs pooled."""
    grf, cop, com = traj.grf[window], traj.cop[window], traj.com[window]
    left, right = grf[:, 1] > _LOADED, grf[:, 3] > _LOADED
    parts = []
    for side, mask in ((0, left & ~right), (2, right & ~left)):
        parts.append((cop[mask, side] - com[mask, 0], cop[mask, side + 1] - com[mask, 1], grf[mask, side], grf[mask, side + 1]))
    x, z, fx, fz = (np.concatenate([p[k] for p in parts]) for k in range(4))
    return x, z, fx, fz


def ip_plot(traj: Trajectory, ax: Axes | None = None, every: int = 10, scale: float = 1.0) -> Figure:
    """Fig. 2: GRF vectors of the single-support phases as lines from the CoP, in the CoM-centred
    gravity-aligned frame (x forward, z up, metres), over the window :meth:`Trajectory.metrics`
    uses. Every ``every``-th sample is drawn; a vector of one body weight is ``scale`` metres
    long. The IP (estimator A) is marked and R² is in the title."""
    fig = cast(Figure, ax.figure) if ax is not None else plt.figure(figsize=(4.8, 6.0))
    ax = ax if ax is not None else fig.add_subplot(1, 1, 1)
    x, z, fx, fz = _single_support(traj, _analysis_window(traj))
    bw = traj.body_weight
    sel = slice(None, None, max(1, int(every)))
    xs, zs, us, ws = x[sel], z[sel], fx[sel] / bw * scale, fz[sel] / bw * scale
    ax.plot(np.stack([xs, xs + us]), np.stack([zs, zs + ws]), color=_GRF_C, lw=0.6, alpha=0.6)
    m = traj.metrics()
    ax.plot([0.0], [0.0], "o", color="k", ms=6, label="CoM")
    if "r2" in m:
        ax.plot([m["ip_x"]], [m["ip_z"]], "*", color="tab:orange", ms=14, mec="k", label="IP")
        ax.set_title(f"GRF in the CoM frame, R² = {m['r2']:.2f}")
    else:
        ax.set_title(f"GRF in the CoM frame (no IP: {m.get('r2_error', 'no single support')})")
    ax.set_xlabel("x relative to CoM (m)")
    ax.set_ylabel("z relative to CoM (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def last_stance(traj: Trajectory, leg: int = 1) -> tuple[int, int]:
    """Sample indices ``(start, stop)`` of ``leg``'s (0 left, 1 right) last complete stance,
    touchdown to lift-off, from the trajectory's contact events."""
    t = traj.time
    down = None
    best: tuple[float, float] | None = None
    for time, side, touchdown in traj.events:
        if side != leg:
            continue
        if touchdown:
            down = time
        elif down is not None and time > down:
            best = (down, time)
            down = None
    if best is None:
        raise ValueError(f"no complete stance of leg {leg} in the trajectory")
    return int(np.searchsorted(t, best[0])), int(np.searchsorted(t, best[1]))


def stance_plot(traj: Trajectory, leg: int = 1) -> Figure:
    """Fig. 3: over ``leg``'s last complete stance (time in % of stance): the CoP relative to the
    CoM (horizontal), the CoM height, and the vertical and horizontal GRF of the stance leg (in
    body weights). Single support is drawn solid, double support faded."""
    i0, i1 = last_stance(traj, leg)
    w = slice(i0, i1 + 1)
    s = 2 * leg
    other = 2 * (1 - leg)
    pct = (traj.time[w] - traj.time[i0]) / max(traj.time[i1] - traj.time[i0], 1e-12) * 100.0
    single = traj.grf[w, other + 1] <= _LOADED
    bw = traj.body_weight
    series = [
        ("CoP − CoM, x (m)", traj.cop[w, s] - traj.com[w, 0]),
        ("CoM height (m)", traj.com[w, 1]),
        ("vertical GRF (BW)", traj.grf[w, s + 1] / bw),
        ("horizontal GRF (BW)", traj.grf[w, s] / bw),
    ]
    fig, axes = plt.subplots(4, 1, figsize=(5.0, 7.5), sharex=True)
    color = _RIGHT_C if leg == 1 else _LEFT_C
    for ax, (label, y) in zip(axes, series):
        ax.plot(pct, np.where(single, y, np.nan), color=color, lw=1.8)
        ax.plot(pct, np.where(single, np.nan, y), color=color, lw=1.8, alpha=0.3)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].set_title(f"{'right' if leg == 1 else 'left'} stance, {traj.time[i1] - traj.time[i0]:.2f} s "
                      "(solid: single support, faded: double support)", fontsize=9)
    axes[-1].set_xlabel("stance (%)")
    fig.tight_layout()
    return fig


def _fig4_data(source: "str | os.PathLike[str] | Sequence[dict[str, Any]]") -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, float, float] | None]:
    """``(r2, cf, stepdown, default)`` from a ``vpp reproduce`` summary.json (or its directory),
    an archive CSV (columns r2, collision_fraction, max_recovered_stepdown_m or max_stepdown_m)
    or a list of point dicts. ``default`` is the default gait's point if the source has it."""
    default = None
    if isinstance(source, (str, os.PathLike)):
        p = Path(source)
        if p.is_dir():
            p = p / "summary.json"
        if p.suffix == ".csv":
            with open(p, newline="") as f:
                rows: list[dict[str, Any]] = list(csv.DictReader(f))
        else:
            summary = json.loads(p.read_text())
            rows = summary["fig4"]
            for row in summary.get("table", []):
                if row.get("gait") == "default" and row.get("metrics"):
                    mt = row["metrics"]
                    default = (float(mt["r2"]), float(mt["collision_fraction"]), float(row["max_stepdown_m"]))
    else:
        rows = list(source)
    key = "max_stepdown_m" if rows and "max_stepdown_m" in rows[0] else "max_recovered_stepdown_m"
    r2 = np.array([float(r["r2"]) for r in rows])
    cf = np.array([float(r["collision_fraction"]) for r in rows])
    sd = np.array([float(r[key]) for r in rows])
    # A gait the archive study could not analyse again has NaN metrics: it has no point.
    keep = np.isfinite(r2) & np.isfinite(cf) & np.isfinite(sd)
    return r2[keep], cf[keep], sd[keep], default


def fig4(summary_or_archive: "str | os.PathLike[str] | Sequence[dict[str, Any]]",
         default: tuple[float, float, float] | None = None) -> Figure:
    """Fig. 4: (a) max recovered step-down (cm) and (b) collision fraction against R², one dot per
    gait, the IP region R² > :data:`IP_R2` shaded and the default gait marked. R² uses a symlog
    axis (non-IP gaits reach R² ≪ 0). ``default``: ``(r2, cf, stepdown_m)``, overriding the
    default row of a summary.json (a CSV has none)."""
    r2, cf, sd, from_source = _fig4_data(summary_or_archive)
    default = default if default is not None else from_source
    fig, axes = plt.subplots(2, 1, figsize=(5.0, 6.0), sharex=True)
    lo = min(float(r2.min()) if r2.size else -1.0, default[0] if default else 0.0)
    for ax, y, label, k in ((axes[0], sd * 100.0, "max step-down (cm)", 2), (axes[1], cf, "collision fraction", 1)):
        ax.axvspan(IP_R2, 1.0, color="tab:orange", alpha=0.2, label=f"IP (R² > {IP_R2})")
        ax.plot(r2, y, "o", color="tab:gray", ms=4, label="archived gaits")
        if default is not None:
            dv = default[k] * (100.0 if k == 2 else 1.0)
            ax.plot([default[0]], [dv], "*", color="tab:purple", ms=14, mec="k", label="default gait")
        ax.set_ylabel(label)
        ax.set_xscale("symlog", linthresh=1.0)
        # Non-IP gaits reach R² ≪ 0; with none, start at 0 so the IP threshold stays in view.
        ax.set_xlim(lo * 1.2 - 0.1 if lo < 0 else 0.0, 1.0)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper left")
    axes[1].set_xlabel("R²")
    fig.tight_layout()
    return fig


def _log_columns(path: Path) -> dict[str, np.ndarray]:
    """The columns of an optimisation run's ``log.csv`` as float arrays (empty cells: NaN)."""
    import csv

    with open(path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path}: no generations logged yet")

    def num(v: str | None) -> float:
        try:
            return float(v) if v not in (None, "") else float("nan")
        except ValueError:
            return float("nan")

    return {k: np.array([num(r.get(k)) for r in rows]) for k in rows[0]}


def convergence(run_dir: "str | os.PathLike[str]") -> Figure:
    """The convergence of an optimisation run (``vpp optimize --out DIR``) from its ``log.csv``:
    (a) the best cost so far, the generation's best and its median per generation (symlog: the
    stages sit at 2000 and 1000, the task term far below); (b) R² of the run's best, the
    generation's best and median; (c) the CMA-ES step size σ and the candidates that fell, were
    unsteady and steady. Logs written before the median columns existed draw without them."""
    c = _log_columns(Path(run_dir) / "log.csv")
    g = c["generation"]
    fig, axes = plt.subplots(3, 1, figsize=(6.0, 7.5), sharex=True)
    ax = axes[0]
    ax.plot(g, c["best_cost"], "-", color="k", label="best so far")
    ax.plot(g, c["gen_best_cost"], ".", color="tab:blue", label="generation best")
    if "gen_median_cost" in c:
        ax.plot(g, c["gen_median_cost"], "-", color="tab:gray", alpha=0.7, label="generation median")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_ylabel("cost")
    ax.legend(fontsize=8)
    ax = axes[1]
    ax.plot(g, c["best_r2"], "-", color="k", label="best so far")
    ax.plot(g, c["gen_best_r2"], ".", color="tab:blue", label="generation best")
    if "gen_median_r2" in c:
        ax.plot(g, c["gen_median_r2"], "-", color="tab:gray", alpha=0.7, label="generation median")
    if np.nanmin(np.concatenate([c["best_r2"], c["gen_best_r2"], [0.0]])) < -1.0:
        ax.set_yscale("symlog", linthresh=1.0)  # non-IP runs reach R² ≪ 0
    ax.set_ylabel("R²")
    ax.legend(fontsize=8)
    ax = axes[2]
    ax.plot(g, c["sigma"], "-", color="tab:purple", label="σ")
    ax.set_yscale("log")
    ax.set_ylabel("σ (normalised)")
    counts = ax.twinx()
    for key, color in (("fell", "tab:red"), ("unsteady", "tab:orange"), ("steady", "tab:green")):
        counts.plot(g, c[key], ".", color=color, ms=3, label=key)
    counts.set_ylabel("candidates")
    counts.legend(fontsize=7, loc="upper right")
    ax.set_xlabel("generation")
    for a in axes:
        a.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def skeleton(traj: Trajectory, i: int, body: dict[str, Any] | None = None) -> dict[str, np.ndarray]:
    """Joint positions (m) at sample ``i`` by forward kinematics of ``traj.q`` (docs/model.md §1.5
    chain from the left ball): keys heel_l, ball_l, ankle_l, knee_l, hip, knee_r, ankle_r,
    heel_r, ball_r, hat. ``body``: the body parameters (default GH2010)."""
    p = body if body is not None else _params.default()["body"]
    q = traj.q[i]

    def e(g: float) -> np.ndarray:
        return np.array([np.cos(g), np.sin(g)])

    g_f = q[2]
    g_s = g_f + q[3]
    g_t = g_s - q[4]
    g_h = g_t + q[6]
    g_tr = g_h - q[7]
    g_sr = g_tr + q[9]
    g_fr = g_sr - q[10]
    ball_l = q[:2].astype(float)
    ankle_l = ball_l - p["ankle_to_ball"] * e(g_f)
    knee_l = ankle_l + p["shank_length"] * e(g_s)
    hip = knee_l + (q[5] - p["thigh_length"]) * e(g_t)
    knee_r = hip + (p["thigh_length"] - q[8]) * e(g_tr)
    ankle_r = knee_r - p["shank_length"] * e(g_sr)
    return {
        "heel_l": ball_l - p["foot_length"] * e(g_f), "ball_l": ball_l, "ankle_l": ankle_l, "knee_l": knee_l,
        "hip": hip, "knee_r": knee_r, "ankle_r": ankle_r,
        "heel_r": ankle_r - (p["foot_length"] - p["ankle_to_ball"]) * e(g_fr),
        "ball_r": ankle_r + p["ankle_to_ball"] * e(g_fr),
        "hat": hip + 2.0 * p["hat_com"] * e(g_h),
    }


_LEG_L = ["hip", "knee_l", "ankle_l", "heel_l", "ball_l", "ankle_l"]
_LEG_R = ["hip", "knee_r", "ankle_r", "heel_r", "ball_r", "ankle_r"]


def _frame_indices(traj: Trajectory, fps: float, seconds: float | None) -> np.ndarray:
    """Sample indices of the frames: ``fps`` per simulated second over the last ``seconds``
    (default: the whole trajectory)."""
    t = traj.time
    start = t[0] if seconds is None else max(t[0], t[-1] - float(seconds))
    times = np.arange(start, t[-1] + 1e-12, 1.0 / float(fps))
    return np.clip(np.searchsorted(t, times), 0, len(t) - 1)


def animate(traj: Trajectory, path: "str | os.PathLike[str]", fps: int = 30, seconds: float | None = None,
            size: tuple[int, int] = (480, 360)) -> list[Path]:
    """Write the gait as a GIF at ``path`` (real time, ``fps`` frames per simulated second, the
    last ``seconds`` or the whole walk): stick figure (left leg blue, right red), ground, and in
    single support the stance foot's GRF line from the CoP through the IP of the gait
    (:meth:`Trajectory.metrics`), drawn in the CoM frame so that the lines converge on the IP.
    Also writes an MP4 next to it if imageio has an ffmpeg plugin. Returns the files written.
    ``size``: frame width, height in pixels."""
    import imageio.v2 as imageio

    idx = _frame_indices(traj, fps, seconds)
    m = traj.metrics()
    ip = np.array([m["ip_x"], m["ip_z"]]) if "r2" in m else None
    bw = traj.body_weight
    body = _params.default()["body"]
    dpi = 100
    fig = plt.figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    frames: list[Any] = []  # RGB uint8 arrays, one per frame
    for i in idx:
        ax.clear()
        pts = skeleton(traj, int(i), body)
        cx = traj.com[i, 0]
        half = 1.0 * size[0] / size[1]
        ax.set_xlim(cx - half, cx + half)
        ax.set_ylim(-0.2, 1.8)
        ax.set_aspect("equal")
        ax.axis("off")
        ax.axhline(0.0, color="0.4", lw=1.5)
        for tick in np.arange(np.floor(cx - half), cx + half, 0.5):
            ax.plot([tick, tick], [0.0, -0.05], color="0.6", lw=1)
        ax.plot(*np.array([pts["hip"], pts["hat"]]).T, color="0.2", lw=4)
        ax.plot(*np.array([pts[k] for k in _LEG_L]).T, color=_LEFT_C, lw=2.5)
        ax.plot(*np.array([pts[k] for k in _LEG_R]).T, color=_RIGHT_C, lw=2.5)
        ax.plot(*traj.com[i], "o", color="k", ms=5)
        if ip is not None:
            ax.plot(*(traj.com[i] + ip), "*", color="tab:orange", ms=10, mec="k")
        for s in (0, 2):
            f = traj.grf[i, s:s + 2]
            if f[1] <= _LOADED:
                continue
            cop = traj.cop[i, s:s + 2]
            # The GRF line from the CoP up to the IP's height (or 1.2 m per body weight).
            reach = ((traj.com[i, 1] + ip[1]) - cop[1]) / f[1] if ip is not None else 1.2 / bw
            tip = cop + f * reach
            ax.plot([cop[0], tip[0]], [cop[1], tip[1]], color=_GRF_C, lw=1.8)
        ax.text(0.02, 0.95, f"t = {traj.time[i]:.2f} s", transform=ax.transAxes, fontsize=9)
        fig.canvas.draw()
        # The Agg canvas (this module selects the Agg backend) has the RGBA buffer.
        frames.append(np.asarray(cast(Any, fig.canvas).buffer_rgba())[..., :3].copy())
    plt.close(fig)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(out, frames, duration=1000.0 / fps, loop=0)
    written = [out]
    import importlib.util

    if importlib.util.find_spec("imageio_ffmpeg") is not None:  # optional: pip install imageio-ffmpeg
        mp4 = out.with_suffix(".mp4")
        # H.264 (yuv420p) needs even sizes; imageio pads to this block (its default, 16, would
        # resize most frames).
        imageio.mimsave(mp4, frames, fps=fps, format="FFMPEG", macro_block_size=2)
        written.append(mp4)
    return written
