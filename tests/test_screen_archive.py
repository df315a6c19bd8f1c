"""scripts/screen_archive.py: which archived gaits it picks, the model files it builds, and one
screened walk against ``vpp evaluate`` of the same model."""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

import pytest

from e2e_support import ROOT, run

_spec = importlib.util.spec_from_file_location("screen_archive", ROOT / "scripts/screen_archive.py")
assert _spec is not None and _spec.loader is not None
screen = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(screen)


def entry(generation: int, r2: float, stage: str = "steady", **params: float) -> str:
    return json.dumps({
        "generation": generation, "index": 0, "evaluation": generation * 11, "cost": r2,
        "stage": stage, "params": params or {"g_glu": 1.0 + generation},
        "metrics": {"r2": r2, "speed_mps": 1.1},
    })


def test_candidates_are_the_steady_gaits_below_the_threshold_most_negative_first() -> None:
    lines = [
        entry(0, -5.0),
        entry(1, -300.0),
        "",
        entry(2, -400.0, stage="unsteady"),
        entry(3, -350.0),
        entry(4, -350.0, g_glu=4.0),  # the same reflex values as generation 3: counted once
        entry(5, -260.0),
        entry(6, -250.0),
    ]
    picked = screen.candidates(lines, below=-252.0, top=10)
    assert [e["generation"] for e in picked] == [3, 1, 5]
    assert [e["generation"] for e in screen.candidates(lines, below=-252.0, top=2)] == [3, 1]
    assert screen.candidates(lines, below=-1000.0, top=10) == []
    # Spread over the ranking: the most and the least negative below the threshold, and between.
    many = [entry(g, -300.0 - g) for g in range(10)]
    spread = screen.candidates(many, below=-252.0, top=4, spread=True)
    assert [e["generation"] for e in spread] == [9, 6, 3, 0]


def test_the_model_gets_the_archived_reflex_values_and_nothing_else() -> None:
    base = {"reflex": {"g_glu": 1.0, "k_p": 2.0}, "body": {"hat_mass": 53.5}}
    model = screen.model_with(base, {"g_glu": 0.5})
    assert model == {"reflex": {"g_glu": 0.5, "k_p": 2.0}, "body": {"hat_mass": 53.5}}
    assert base["reflex"]["g_glu"] == 1.0, "the base model must not change"
    with pytest.raises(ValueError, match="g_nope"):
        screen.model_with(base, {"g_nope": 1.0})


def test_a_screened_gait_walks_as_vpp_evaluate_walks_its_model(vpp: Path, tmp_path: Path) -> None:
    base = json.loads(run([vpp, "params", "--default"]).stdout)
    changed = dict(base["reflex"], g_glu=base["reflex"]["g_glu"] * 0.98)
    rundir = tmp_path / "run"
    rundir.mkdir()
    (rundir / "best.json").write_text(json.dumps(base))
    (rundir / "archive.jsonl").write_text(entry(7, -2.0, **changed) + "\n")
    out = tmp_path / "screen.csv"
    assert screen.main([str(rundir), "--below", "-1", "--top", "5", "--scheme", "multirate",
                        "--seconds", "12", "--vpp", str(vpp), "--out", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 1 and rows[0]["generation"] == "7"
    model = json.loads(Path(rows[0]["model"]).read_text())
    assert model["reflex"] == changed
    direct = json.loads(run([vpp, "evaluate", "--params", rows[0]["model"], "--seconds", "12",
                             "--json", "--scheme", "multirate"]).stdout)
    assert float(rows[0]["speed_mps"]) == direct["speed_mps"]
    assert rows[0]["steady"] == str(direct["steady"])
    default = json.loads(run([vpp, "evaluate", "--seconds", "12", "--json"]).stdout)
    assert direct["speed_mps"] != default["speed_mps"], "the archived values must take effect"
