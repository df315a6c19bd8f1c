"""The hand-written ``_core.pyi`` matches the compiled module (mypy's stubtest), and the
package type-checks against it."""

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mypy")

PKG = Path(__file__).resolve().parents[1] / "python" / "vppwalker"


def run(*args):
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, timeout=600)


def test_stubtest_core_module_matches_its_stub():
    r = run("mypy.stubtest", "vppwalker._core")
    assert r.returncode == 0, r.stdout + r.stderr


def test_package_is_typed():
    assert (PKG / "py.typed").is_file() and (PKG / "_core.pyi").is_file()


def test_the_whole_package_type_checks():
    # Users get py.typed: what they import must type-check (numpy, matplotlib, gymnasium, zenoh
    # and SB3 ship their own types).
    r = run("mypy", "--config-file", str(PKG.parents[1] / "pyproject.toml"), str(PKG))
    assert r.returncode == 0, r.stdout + r.stderr
