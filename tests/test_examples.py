"""Every script under ``examples/`` runs, with short settings through its own flags.

``train_ppo.py`` and ``reproduce_paper.py`` run through the documented commands of
``test_docs_run.py`` (the README's training line and the quick-start); the remote pair runs here
against a real ``vpp-bridge`` server on a free loopback port, the way their docstrings say to
use them.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from e2e_support import ROOT, free_port, run

HAS_SB3 = importlib.util.find_spec("stable_baselines3") is not None
HAS_ZENOH = importlib.util.find_spec("zenoh") is not None

# Where each example script is run.
COVERED = {
    "train_ppo.py": "tests/test_docs_run.py (py-gym README: train_ppo.py --timesteps 20000)",
    "reproduce_paper.py": "tests/test_docs_run.py (README: bash scripts/quickstart.sh)",
    "remote_train.py": "tests/test_examples.py::test_remote_pair",
    "stream_rollouts.py": "tests/test_examples.py::test_remote_pair",
}


def test_every_example_script_is_run_somewhere() -> None:
    scripts = {p.name for p in (ROOT / "examples").glob("*.py")}
    assert scripts == set(COVERED), (sorted(scripts - set(COVERED)), sorted(set(COVERED) - scripts))
    docs_runner = (ROOT / "tests" / "test_docs_run.py").read_text()
    assert "examples/train_ppo.py" in (ROOT / "py-gym" / "README.md").read_text()
    assert "examples/reproduce_paper.py" in (ROOT / "scripts" / "quickstart.sh").read_text()
    assert '"bash scripts/quickstart.sh"' in docs_runner and "examples/train_ppo.py" in docs_runner


def wait_listening(port: int, proc: subprocess.Popen, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, f"server exited: {proc.stderr.read() if proc.stderr else ''}"
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    pytest.fail(f"server not listening on {port} after {timeout} s")


@pytest.mark.skipif(not (HAS_SB3 and HAS_ZENOH), reason="needs stable-baselines3 and eclipse-zenoh (lean venv, VPP_LEAN=1)")
def test_remote_pair(vpp_bridge: Path) -> None:
    """A server, the rollout printer subscribed to it and PPO training against it: the printer
    sees chunks of the training's walkers, the trainer reports its steps."""
    port, ns = free_port(), "examples"
    endpoint = f"tcp/127.0.0.1:{port}"
    server = subprocess.Popen([vpp_bridge, "serve", "--envs", "2", "--name", "s0", "--namespace", ns,
                               "--listen", endpoint, "--chunk-steps", "8"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        wait_listening(port, server)
        printer = subprocess.Popen([sys.executable, ROOT / "examples/stream_rollouts.py", "--connect", endpoint,
                                    "--namespace", ns, "--max-items", "3", "--timeout", "120"],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        try:
            trained = run([sys.executable, ROOT / "examples/remote_train.py", "--connect", endpoint,
                           "--namespace", ns, "--timesteps", "256", "--n-steps", "64"], timeout=600)
            out, err = printer.communicate(timeout=120)
        finally:
            if printer.poll() is None:
                printer.kill()
        assert "2 remote walkers" in trained.stdout, trained.stdout[-2000:]
        assert "steps/s" in trained.stdout
        assert printer.returncode == 0, err
        lines = [line for line in out.splitlines() if " chunk: " in line or " episode: " in line]
        assert len(lines) == 3, out
        assert all("lost 0" in line for line in lines), out
    finally:
        server.kill()
        server.wait(timeout=10)


@pytest.mark.skipif(not HAS_SB3, reason="needs stable-baselines3 (lean venv, VPP_LEAN=1)")
def test_train_ppo_keep_best_scores_the_best_validated_policy(tmp_path: Path) -> None:
    """``--keep-best``: the policy scored and saved as ``model.zip`` is the one of the validation
    with the fewest falls, then the lowest metric (``best.json`` says which), not the last one,
    which is kept as ``final.zip``."""
    import torch
    from stable_baselines3 import PPO

    out = tmp_path / "run"
    run([sys.executable, ROOT / "examples/train_ppo.py", "--task", "speed", "--timesteps", "1024", "--n-envs", "2",
         "--val-every", "256", "--val-seeds", "1", "--test-seeds", "1", "--keep-best", "--out", out], timeout=600)
    validated = [(int(r["val_falls"]), float(r["val_metric"]), int(r["timesteps"]))
                 for r in csv.DictReader(open(out / "learning_curve.csv")) if r["val_metric"] not in ("", "nan")]
    assert len(validated) >= 3, validated
    falls, metric, steps = min(validated)
    best = json.loads((out / "best.json").read_text())
    assert (best["timesteps"], best["val_falls"]) == (steps, falls), (best, validated)
    assert best["val_metric"] == pytest.approx(metric)
    # PPO updates after every rollout, the last validated one too: the final policy is newer.
    kept, best_zip, final = (PPO.load(out / f, device="cpu").policy.state_dict()
                             for f in ("model.zip", "best.zip", "final.zip"))
    assert all(torch.equal(kept[k], best_zip[k]) for k in kept)
    assert not all(torch.equal(kept[k], final[k]) for k in kept)

    # Re-scoring a re-scored policy (a results/rl directory: the model beside the score.json of
    # its last scoring) records the training command and the last scoring only.
    init = out
    for again in ("rescore1", "rescore2"):
        run([sys.executable, ROOT / "examples/train_ppo.py", "--task", "speed", "--init", init, "--score-only",
             "--test-seeds", "1", "--out", tmp_path / again], timeout=600)
        init = tmp_path / again
        shutil.copy(out / "model.zip", init / "model.zip")
    parts = json.loads((init / "score.json").read_text())["command"].split(" && ")
    assert len(parts) == 2 and "--score-only" not in parts[0] and str(init) in parts[1], parts
