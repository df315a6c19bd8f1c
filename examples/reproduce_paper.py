"""The paper's figures for the default gait and the two optimised gaits of results/.

    PYTHONPATH=py-gym/python .venv/bin/python examples/reproduce_paper.py [OUT_DIR]

Writes into OUT_DIR (default ``figures/``): fig2_<gait>.png, fig3_<gait>.png and gait_<gait>.gif
(plus .mp4 with imageio-ffmpeg) for ``default``, ``ip`` (results/ip_gait.json) and ``non_ip`` (results/non_ip_gait.json), and
fig4.png from results/fig4_sample.csv with the default gait marked.
"""

from __future__ import annotations

import sys
from pathlib import Path

import vppwalker
from vppwalker import figures, plots

ROOT = Path(__file__).resolve().parents[1]
GAITS = {"default": None, "ip": ROOT / "results/ip_gait.json", "non_ip": ROOT / "results/non_ip_gait.json"}


def max_stepdown(params, heights=(0.01, 0.02, 0.03, 0.04, 0.05, 0.06), seconds: float = 20.0) -> float:
    """Largest step-down height (m) walked for ``seconds`` without a fall, stopping at the first
    failure (a simple stand-in for ``vpp stepdown``)."""
    best = 0.0
    for h in heights:
        t = vppwalker.simulate(params, seconds=seconds, terrain={"step_down": {"height": h, "at": {"distance": 3.0}}})
        if t.summary["fell"]:
            break
        best = h
    return best


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    default_point = None
    for name, path in GAITS.items():
        params = None if path is None else vppwalker.params.load(path)
        files, m = figures.gait_figures(name, params, out, seconds=20.0, fps=20, animation_seconds=3.0)
        print(f"{name:8s} R² {m.get('r2', float('nan')):8.3f}  speed {m['speed_mps']:.3f} m/s  "
              f"CF {m.get('collision_fraction', float('nan')):.3f}  fell {m['fell']}  "
              f"-> {', '.join(f.name for f in files)}")
        if name == "default":
            default_point = (m["r2"], m["collision_fraction"], max_stepdown(params))
    plots.save(plots.fig4(ROOT / "results/fig4_sample.csv", default=default_point), out / "fig4.png")
    print(f"figures in {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("figures"))
