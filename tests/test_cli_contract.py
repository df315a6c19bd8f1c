"""The command-line contract of every ``vpp`` subcommand (and of ``vpp-bridge``): the keys and
types of the JSON it prints, the files it writes, and its exit code and message on bad input.

Exit codes: 0 success, 2 bad input (clap's usage errors and every rejected value or file), and
the message names what to fix.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

import pytest

from e2e_support import run

SUMMARY = {
    "fell": bool, "fall_reason": (type(None), dict), "sim_seconds": float, "distance_m": float,
    "speed_mps": float, "step_length_m": float, "stride_time_s": float, "touchdowns": int,
    "window_start_s": float, "wall_seconds": float, "realtime_factor": float,
}
METRICS = {
    "r2": float, "ip_x_m": float, "ip_z_m": float, "r2_lsq": float, "collision_fraction": float,
    "mos_range_m": float, "steady": bool, "heel_strikes": int, "metrics_error": type(None),
    "metrics": dict,
}


def check_types(obj: dict, schema: dict) -> None:
    assert set(obj) == set(schema), (sorted(set(obj) - set(schema)), sorted(set(schema) - set(obj)))
    for key, types in schema.items():
        value = obj[key]
        if types is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)  # JSON writes 2.0 as 2.0, but be lenient with integral floats
        assert isinstance(value, types), f"{key}: {value!r} is not {types}"


def vpp_json(vpp: Path, *args: str) -> dict:
    return json.loads(run([vpp, *args, "--json"]).stdout)


def test_simulate_json_keys_and_types(vpp: Path) -> None:
    out = vpp_json(vpp, "simulate", "--seconds", "3")
    check_types(out, SUMMARY)
    assert out["fell"] is False and out["sim_seconds"] == 3.0
    assert out["realtime_factor"] > 0 and out["distance_m"] > 2.0


def test_simulate_writes_csv_and_json_trajectories(vpp: Path, tmp_path: Path) -> None:
    run([vpp, "simulate", "--seconds", "0.5", "--out", tmp_path / "t.csv"])
    with open(tmp_path / "t.csv") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert header[0] == "time" and len(header) > 50, header[:5]
    assert len(rows) - 1 == 500 + 1 or len(rows) - 1 == 500, len(rows)  # 1 ms samples
    assert all(len(r) == len(header) for r in rows[1:])
    run([vpp, "simulate", "--seconds", "0.5", "--out", tmp_path / "t.json"])
    traj = json.loads((tmp_path / "t.json").read_text())
    assert len(traj["time"]) == len(rows) - 1
    assert {"q", "grf", "cop", "activation", "stimulation"} <= set(traj)


def test_evaluate_json_has_the_summary_and_the_metrics(vpp: Path) -> None:
    out = vpp_json(vpp, "evaluate", "--seconds", "12")
    check_types(out, {**SUMMARY, **METRICS})
    assert 0.5 < out["r2"] <= 1.0 and 0.0 <= out["collision_fraction"] <= 1.0
    assert out["steady"] is True and out["heel_strikes"] >= 6


def test_evaluate_too_short_for_metrics_says_why(vpp: Path) -> None:
    out = vpp_json(vpp, "evaluate", "--seconds", "6")
    assert out["metrics"] is None and out["r2"] is None
    assert "needed" in out["metrics_error"], out["metrics_error"]


BENCH_ROW = {
    "name": str, "description": str, "step_s": float, "substeps": (int, type(None)),
    "realtime_factor": float, "ratio_to_fine": float, "speed_err": float, "step_length_err": float,
    "stride_time_err": float, "r2_err": (float, type(None)), "cf_err": (float, type(None)),
    "faithful": bool, "deterministic": bool, "fell": bool,
}


def test_bench_json_has_the_reference_every_scheme_and_the_batch(vpp: Path) -> None:
    out = vpp_json(vpp, "bench", "--seconds", "1.5", "--repeats", "1", "--batch-steps", "5")
    assert set(out) == {"seconds", "reference", "schemes", "batch"}
    assert out["reference"]["name"] == "reference" and out["reference"]["fell"] is False
    names = [s["name"] for s in out["schemes"]]
    assert names[0] == "fine" and "default" in names, names
    for row in out["schemes"]:
        check_types(row, BENCH_ROW)
        assert row["realtime_factor"] > 0 and row["deterministic"] is True, row
        # 1.5 s is too short for the R² window (from 5 s): no R², so no row passes the gates.
        assert row["r2_err"] is None and row["faithful"] is False, row
    assert out["schemes"][0]["ratio_to_fine"] == 1.0
    batch = out["batch"]
    assert batch["envs"] == 16 and batch["dt_ctrl_s"] == 0.01
    assert batch["threads_1_steps_per_s"] > 0 and batch["threads_2_steps_per_s"] > 0


def test_stepdown_json(vpp: Path) -> None:
    out = vpp_json(vpp, "stepdown", "--max-height", "0.01")
    assert set(out) == {"max_recovered_m", "first_failure_m", "recovered_above_failure_m",
                        "trials", "options", "wall_seconds"}
    assert out["max_recovered_m"] == 0.01 and out["first_failure_m"] is None
    (trial,) = out["trials"]
    assert set(trial) == {"height_m", "recovered", "edge_time_s", "fall_reason", "sim_seconds"}
    assert trial["recovered"] is True and trial["height_m"] == 0.01


@pytest.mark.parametrize("which", ["--default", "--paper"])
def test_params_print_a_file_that_simulate_reads_back(vpp: Path, tmp_path: Path, which: str) -> None:
    text = run([vpp, "params", which]).stdout
    params = json.loads(text)
    assert {"body", "ground", "limits", "muscles", "reflex", "controller", "initial"} <= set(params)
    assert len(params["reflex"]) == 27
    f = tmp_path / "p.json"
    f.write_text(text)
    out = vpp_json(vpp, "simulate", "--params", str(f), "--seconds", "1")
    assert out["sim_seconds"] == 1.0


def test_params_default_and_paper_differ_only_in_the_reflexes(vpp: Path) -> None:
    a = json.loads(run([vpp, "params", "--default"]).stdout)
    b = json.loads(run([vpp, "params", "--paper"]).stdout)
    assert a["reflex"] != b["reflex"]
    assert {k: v for k, v in a.items() if k != "reflex"} == {k: v for k, v in b.items() if k != "reflex"}


def test_optimize_writes_its_run_directory_and_resumes(vpp: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    args = ["optimize", "--task", "max_r2", "--seconds", "8", "--lambda", "2", "--quiet", "--out", out,
            "--python", sys.executable]
    run([vpp, *args, "--generations", "1"])
    for name in ("best.json", "archive.jsonl", "log.csv", "checkpoint.json", "convergence.png"):
        assert (out / name).exists(), name
    checkpoint = json.loads((out / "checkpoint.json").read_text())
    assert {"version", "config", "fitness_bits"} <= set(checkpoint)
    assert len(checkpoint["fitness_bits"]) == 1
    with open(out / "log.csv") as f:
        log = list(csv.DictReader(f))
    assert [r["generation"] for r in log] == ["0"] and float(log[0]["best_cost"]) > 0
    assert float(log[0]["gen_median_cost"]) >= float(log[0]["gen_best_cost"])
    assert list(log[0])[-1] == "wall_s"  # the wall clock stays the last column
    # best.json is a parameter file the other commands take.
    vpp_json(vpp, "simulate", "--params", str(out / "best.json"), "--seconds", "1")
    run([vpp, *args, "--generations", "2"])  # resumes from the checkpoint: one more generation
    checkpoint = json.loads((out / "checkpoint.json").read_text())
    assert len(checkpoint["fitness_bits"]) == 2
    with open(out / "log.csv") as f:
        assert [r["generation"] for r in csv.DictReader(f)] == ["0", "1"]


def test_optimize_takes_the_integrator_flags_and_its_checkpoint_keeps_them(vpp: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    args = ["optimize", "--task", "min_r2", "--seconds", "2", "--skip", "1", "--lambda", "2", "--quiet",
            "--no-figures", "--out", out, "--generations", "1"]
    run([vpp, *args, "--scheme", "multirate", "--step", "0.0005", "--substeps", "10"])
    sim = json.loads((out / "checkpoint.json").read_text())["config"]["sim"]
    assert sim["step"] == 0.0005 and sim["scheme"]["multirate"]["substeps"] == 10, sim
    # Another engine is another run: resuming without the flags is refused, naming the setting.
    done = run([vpp, *args], check=False)
    assert done.returncode != 0 and "sim differs" in done.stderr, done.stderr


def test_paper_table_walks_every_gait_under_the_integrator_flags(vpp: Path, tmp_path: Path) -> None:
    readme = tmp_path / "README.md"
    readme.write_text("before\n<!-- paper-table -->\nold\n<!-- /paper-table -->\nafter\n")
    args = ["paper-table", "--gait", "default=gh2010", "--max-stepdown", "0.01", "--threads", "1"]
    fine = run([vpp, *args, "--scheme", "semi-implicit-euler", "--readme", readme]).stdout
    rows = [line for line in fine.splitlines() if line.startswith("| default |")]
    assert len(rows) == 1, fine
    r2_cell = rows[0].split("|")[2].split("/")[0].strip()
    walked = json.loads(run([vpp, "evaluate", "--seconds", "20", "--json", "--scheme",
                             "semi-implicit-euler"]).stdout)
    assert r2_cell == f"{walked['r2']:.3f}", (r2_cell, walked["r2"])
    assert fine.strip() in readme.read_text() and "old" not in readme.read_text()
    default = run([vpp, *args]).stdout
    assert default != fine, "the default engine and the fine scheme walk different gaits"


BAD_INPUT = [
    (["simulate", "--bogus"], "unexpected argument"),
    (["simulate", "--seconds", "abc"], "invalid value"),
    (["simulate", "--seconds=-1"], "must be positive"),
    (["simulate", "--seconds", "nan"], "must be positive"),
    (["simulate", "--step", "0"], "step"),
    (["simulate", "--substeps", "0"], "substeps"),
    (["simulate", "--terrain", "stepdown:abc"], "not a number"),
    (["simulate", "--params", "/nonexistent/p.json"], "No such file"),
    (["evaluate", "--seconds", "0"], "must be positive"),
    (["stepdown", "--max-height=-0.01"], "max"),
    (["optimize", "--task", "bogus", "--out", "{tmp}"], "invalid value"),
    (["optimize", "--task", "max_r2"], "--out"),
    (["optimize", "--task", "max_r2", "--sigma0=-1", "--out", "{tmp}"], "sigma"),
    (["optimize", "--task", "max_r2", "--optimize", "no_such_param", "--out", "{tmp}"], "no_such_param"),
    (["reproduce", "--budget", "bogus", "--out", "{tmp}"], "budget"),
    (["params", "--default", "--paper"], "cannot be used with"),
    (["bench", "--seconds", "0"], "--seconds"),
    (["paper-table", "--gait", "default=gh2010", "--step", "0.5"], "step"),
]


@pytest.mark.parametrize(("args", "message"), BAD_INPUT, ids=[" ".join(a) for a, _ in BAD_INPUT])
def test_bad_input_exits_2_with_a_message(vpp: Path, tmp_path: Path, args: list[str], message: str) -> None:
    done = run([vpp, *(a.format(tmp=tmp_path / "out") for a in args)], check=False, timeout=60)
    assert done.returncode == 2, (done.returncode, done.stdout[-500:], done.stderr[-500:])
    assert message.lower() in done.stderr.lower(), done.stderr
    assert "panicked" not in done.stderr


@pytest.mark.parametrize("problem", ["not json", '{"reflex": {"g_sol": "x"}}',
                                     '{"no_such_section": {}}', '{"reflex": {"g_sol": NaN}}',
                                     '{"body": {"foot_mass": -1.0}}'])
def test_a_bad_parameter_file_is_rejected_with_what_to_fix(vpp: Path, tmp_path: Path, problem: str) -> None:
    f = tmp_path / "bad.json"
    f.write_text(problem)
    done = run([vpp, "simulate", "--params", f, "--seconds", "1"], check=False)
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert done.stderr.startswith("vpp: ") and len(done.stderr) > 20, done.stderr
    assert "panicked" not in done.stderr


def test_simulate_summary_is_deterministic(vpp: Path) -> None:
    a, b = (vpp_json(vpp, "simulate", "--seconds", "2") for _ in range(2))
    for key in SUMMARY:
        if key not in ("wall_seconds", "realtime_factor"):
            assert a[key] == b[key] or (isinstance(a[key], float) and math.isnan(a[key])), key


def test_bridge_help_and_bad_flag(vpp_bridge: Path) -> None:
    assert "serve" in run([vpp_bridge, "--help"]).stdout
    done = run([vpp_bridge, "serve", "--bogus"], check=False)
    assert done.returncode == 2 and "unexpected argument" in done.stderr


def test_bridge_archive_study_rejects_a_bad_timeout_before_connecting(vpp_bridge: Path, tmp_path: Path) -> None:
    assert "archive-study" in run([vpp_bridge, "--help"]).stdout
    out = tmp_path / "study.csv"
    done = run([vpp_bridge, "archive-study", str(tmp_path), "--out", str(out), "--timeout", "0"], check=False,
               timeout=60)
    assert done.returncode == 1 and "--timeout 0 must be a positive number" in done.stderr, done.stderr
    assert "panicked" not in done.stderr and not out.exists()


def run_in_terminal(argv: list[str], timeout: float = 120) -> str:
    """Runs a command with stderr and stdout on a pseudo-terminal; returns what it wrote."""
    import os
    import pty
    import select
    import subprocess as sp

    import fcntl
    import struct
    import termios

    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 200, 0, 0))  # 200 columns
    proc = sp.Popen(argv, stdout=follower, stderr=follower, stdin=sp.DEVNULL, close_fds=True)
    os.close(follower)
    chunks = []
    try:
        while True:
            ready, _, _ = select.select([leader], [], [], timeout)
            if not ready:
                proc.kill()
                raise AssertionError(f"{argv} wrote nothing for {timeout} s")
            try:
                data = os.read(leader, 65536)
            except OSError:  # the follower side closed: the process is done
                break
            if not data:
                break
            chunks.append(data)
    finally:
        os.close(leader)
        proc.wait(timeout=30)
    assert proc.returncode == 0, b"".join(chunks)[-2000:]
    return b"".join(chunks).decode(errors="replace")


def test_long_commands_draw_a_bar_on_a_terminal(vpp: Path, tmp_path: Path) -> None:
    out = run_in_terminal([str(vpp), "optimize", "--task", "max_r2", "--generations", "2", "--seconds", "8",
                           "--lambda", "2", "--out", str(tmp_path / "run")])
    assert "[max_r2]" in out and "ETA" in out and "2/2" in out, out[-1500:]
    assert "evals/s" in out and "best" in out
    assert "gen    0" not in out  # the plain lines are for logs, not terminals
    out = run_in_terminal([str(vpp), "stepdown", "--max-height", "0.01"])
    assert "[stepdown]" in out and "1/1" in out and "ETA" in out


def test_long_commands_write_plain_lines_to_a_log_and_nothing_when_quiet(vpp: Path, tmp_path: Path) -> None:
    args = ["optimize", "--task", "max_r2", "--generations", "1", "--seconds", "8", "--lambda", "2"]
    done = run([vpp, *args, "--out", tmp_path / "a"])
    assert "[max_r2] gen    0" in done.stderr and "\x1b[" not in done.stderr, done.stderr
    assert run([vpp, *args, "--out", tmp_path / "b", "--quiet"]).stderr == ""
    done = run([vpp, "stepdown", "--max-height", "0.01"])
    assert "[stepdown] step-down heights: 1/1" in done.stderr, done.stderr
    assert run([vpp, "stepdown", "--max-height", "0.01", "--quiet"]).stderr == ""


def test_optimize_without_a_working_python_still_succeeds_and_says_so(vpp: Path, tmp_path: Path) -> None:
    args = ["optimize", "--task", "max_r2", "--seconds", "8", "--lambda", "2", "--generations", "1"]
    done = run([vpp, *args, "--out", tmp_path / "a", "--python", tmp_path / "no-python"])
    assert "no convergence plot" in done.stderr and not (tmp_path / "a" / "convergence.png").exists()
    run([vpp, *args, "--out", tmp_path / "b", "--no-figures", "--python", sys.executable])
    assert not (tmp_path / "b" / "convergence.png").exists()
