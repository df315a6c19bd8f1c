#!/usr/bin/env python3
"""Screen an optimisation archive under another integrator: the study's "search fast, confirm
faithfully" step (results/README.md, non-IP legs 7 and 6).

A run of ``vpp optimize`` scores every walk under its own engine (the 1 ms default) and stores
the steady ones in ``DIR/archive.jsonl``. The non-IP R² is the ratio of two nearly equal sums
and the optimiser drifts to gaits whose steadiness the default engine's remaining error
decides (legs 4 and 5 fell under the RK4 reference). This script takes the ``--top`` archived
gaits with the most negative R² (below ``--below``), builds each one's model file from the run's
``best.json`` with the archived reflex values, and walks it with ``vpp evaluate`` under
``--scheme`` (the fine scheme by default: within 0.1 % of RK4 on the gait measures at a
thirteenth of its cost). It writes one CSV row per gait, most negative first, and leaves the
model files beside it so the survivors can be confirmed under RK4 by hand.

    python3 scripts/screen_archive.py runs/study17/nonip7 --below -252 --top 40 \\
        --out results/study17/non_ip_leg7_screen.csv

Only the standard library is used: it runs before any virtual environment exists.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, Iterable


def candidates(lines: Iterable[str], below: float, top: int,
               spread: bool = False) -> list[dict[str, Any]]:
    """The steady archived gaits with R² < ``below``, most negative first, at most ``top``
    (gaits with identical reflex values count once). With ``spread``, the ``top`` are taken
    evenly over the whole ranking instead of from its most negative end: how far down the
    faithful survivors go, not only whether the extremes survive."""
    seen: set[str] = set()
    rows = []
    for line in lines:
        if not line.strip():
            continue
        entry = json.loads(line)
        r2 = entry.get("metrics", {}).get("r2")
        if entry.get("stage") != "steady" or r2 is None or not r2 < below:
            continue
        key = json.dumps(entry["params"], sort_keys=True)
        if key in seen:
            continue
        seen.add(key)
        rows.append(entry)
    rows.sort(key=lambda e: e["metrics"]["r2"])
    if spread and len(rows) > top:
        step = (len(rows) - 1) / max(top - 1, 1)
        return [rows[round(i * step)] for i in range(top)]
    return rows[:top]


def model_with(base: dict[str, Any], params: dict[str, float]) -> dict[str, Any]:
    """``base`` (a whole model file) with the archived reflex values in its ``reflex`` table.
    An archived name the table does not have is an error: it would silently walk the base."""
    model = json.loads(json.dumps(base))
    reflex = model["reflex"]
    unknown = sorted(set(params) - set(reflex))
    if unknown:
        raise ValueError(f"archived parameters not in the model's reflex table: {unknown}")
    reflex.update(params)
    return model


def evaluate(vpp: str, model_file: Path, scheme: str, seconds: float) -> dict[str, Any]:
    """``vpp evaluate --json`` of one model file under ``scheme``."""
    out = subprocess.run(
        [vpp, "evaluate", "--params", str(model_file), "--seconds", str(seconds), "--json",
         "--scheme", scheme],
        check=True, capture_output=True, text=True,
    ).stdout
    return json.loads(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="a `vpp optimize --out` directory")
    ap.add_argument("--below", type=float, default=-1.0, help="R² threshold (archived value)")
    ap.add_argument("--top", type=int, default=20, help="how many gaits to walk")
    ap.add_argument("--scheme", default="semi-implicit-euler", help="`vpp evaluate --scheme`")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--vpp", default="target/release/vpp")
    ap.add_argument("--spread", action="store_true",
                    help="take the --top evenly over the ranking, not its most negative end")
    ap.add_argument("--jobs", type=int, default=1, help="walks at once (rows keep their order)")
    ap.add_argument("--out", type=Path, required=True, help="CSV to write")
    args = ap.parse_args(argv)
    if args.top < 1 or args.jobs < 1:
        ap.error("--top and --jobs must be at least 1")

    base = json.loads((args.run / "best.json").read_text())
    with open(args.run / "archive.jsonl") as f:
        picked = candidates(f, args.below, args.top, args.spread)
    models = args.out.with_suffix("")
    models.mkdir(parents=True, exist_ok=True)
    fields = ["generation", "evaluation", "r2_archived", "speed_archived", "r2", "speed_mps",
              "step_length_m", "collision_fraction", "steady", "fell", "fall_reason", "model"]
    with open(args.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        files = []
        for entry in picked:
            model_file = models / f"g{entry['generation']}_e{entry['evaluation']}.json"
            model_file.write_text(json.dumps(model_with(base, entry["params"]), indent=1))
            files.append(model_file)
        with ThreadPoolExecutor(args.jobs) as pool:
            walks = pool.map(lambda m: evaluate(args.vpp, m, args.scheme, args.seconds), files)
            for i, (entry, model_file, r) in enumerate(zip(picked, files, walks)):
                write_row(w, entry, model_file, r)
                f.flush()
                print(f"[screen] {i + 1}/{len(picked)} archived R² {entry['metrics']['r2']:.1f} "
                      f"-> {args.scheme} R² {r.get('r2')} steady {r.get('steady')} "
                      f"fell {r.get('fell')}", file=sys.stderr)
    return 0


def write_row(w: csv.DictWriter, entry: dict[str, Any], model_file: Path,
              r: dict[str, Any]) -> None:
    """One CSV row: the archived gait and what its walk under the screening scheme gave."""
    w.writerow({
        "generation": entry["generation"], "evaluation": entry["evaluation"],
        "r2_archived": entry["metrics"]["r2"], "speed_archived": entry["metrics"]["speed_mps"],
        "r2": r.get("r2"), "speed_mps": r.get("speed_mps"),
        "step_length_m": r.get("step_length_m"),
        "collision_fraction": r.get("collision_fraction"),
        "steady": r.get("steady"), "fell": r.get("fell"),
        "fall_reason": json.dumps(r.get("fall_reason")) if r.get("fall_reason") else "",
        "model": str(model_file),
    })

if __name__ == "__main__":
    sys.exit(main())
