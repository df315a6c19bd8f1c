"""The paper's figures for the default gait and the two optimised gaits of results/.

Typical usage (after scripts/python-env.sh):

    .venv/bin/python examples/reproduce_paper.py [OUT_DIR] [--seconds 20] [--max-stepdown 0.06]

Writes into OUT_DIR (default ``figures/``): fig2_<gait>.png, fig3_<gait>.png and gait_<gait>.gif
(plus .mp4 with imageio-ffmpeg) for ``default``, ``ip`` (results/ip_gait.json) and ``non_ip`` (results/non_ip_gait.json), and
fig4.png from results/fig4_sample.csv with the default gait marked.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import vppwalker
from vppwalker import figures, plots

ROOT = Path(__file__).resolve().parents[1]
GAITS = {"default": None, "ip": ROOT / "results/ip_gait.json", "non_ip": ROOT / "results/non_ip_gait.json"}


def max_stepdown(params, max_height: float = 0.06, seconds: float = 20.0) -> float:
    """Largest step-down height (m, 1 cm steps up to ``max_height``) walked for ``seconds``
    without a fall, stopping at the first failure (a simple stand-in for ``vpp stepdown``)."""
    best = 0.0
    for h in [0.01 * i for i in range(1, round(max_height / 0.01) + 1)]:
        t = vppwalker.simulate(params, seconds=seconds, terrain={"step_down": {"height": h, "at": {"distance": 3.0}}})
        if t.summary["fell"]:
            break
        best = h
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", type=Path, default=Path("figures"), help="output directory")
    ap.add_argument("--seconds", type=float, default=20.0, help="length of each walk (s)")
    ap.add_argument("--animation-seconds", type=float, default=3.0, help="animated tail of each walk (s)")
    ap.add_argument("--max-stepdown", type=float, default=0.06, help="largest step-down tried for Fig. 4 (m)")
    args = ap.parse_args()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    default_point = None
    for name, path in GAITS.items():
        params = None if path is None else vppwalker.params.load(path)
        files, m = figures.gait_figures(name, params, out, seconds=args.seconds, fps=20,
                                         animation_seconds=args.animation_seconds)
        print(f"{name:8s} R² {m.get('r2', float('nan')):8.3f}  speed {m['speed_mps']:.3f} m/s  "
              f"CF {m.get('collision_fraction', float('nan')):.3f}  fell {m['fell']}  "
              f"-> {', '.join(f.name for f in files)}")
        if name == "default":
            default_point = (m["r2"], m["collision_fraction"], max_stepdown(params, args.max_stepdown, args.seconds))
    plots.save(plots.fig4(ROOT / "results/fig4_sample.csv", default=default_point), out / "fig4.png")
    print(f"figures in {out}")


if __name__ == "__main__":
    main()
