#!/usr/bin/env bash
# Creates the project's Python venv (.venv at the repo root, gitignored), installs the test and
# training dependencies from PyPI, and builds the py-gym extension in release mode into it.
#
#   scripts/python-env.sh            # venv + deps + `maturin develop --release --features test-hooks`
#   VPP_LEAN=1 scripts/python-env.sh # skip stable-baselines3/torch (~2.8 GB of CUDA wheels)
#
# Prints the venv's python path last, so callers can do: PY=$(scripts/python-env.sh | tail -1).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${VPP_VENV:-.venv}"
PYTHON="${PYTHON:-python3}"

if [ ! -x "$VENV/bin/python" ]; then
    echo "== creating $VENV" >&2
    "$PYTHON" -m venv "$VENV"
fi
PY="$VENV/bin/python"
export VIRTUAL_ENV="$PWD/$VENV"
export PATH="$VIRTUAL_ENV/bin:$PATH"

need() { "$PY" -c "import $1" 2>/dev/null; }
pkgs=()
[ -x "$VENV/bin/maturin" ] || pkgs+=("maturin>=1.9,<2")
need gymnasium || pkgs+=("gymnasium==1.4.*")
need pytest || pkgs+=("pytest")
need numpy || pkgs+=("numpy")
# Type checks: mypy.stubtest of vppwalker._core against _core.pyi (py-gym/tests/test_stubs.py).
need mypy || pkgs+=("mypy")
# Figures and animations (vppwalker.plots, vppwalker.figures); imageio-ffmpeg (a wheel that
# bundles an ffmpeg binary, ~30 MB) writes the MP4s.
need matplotlib || pkgs+=("matplotlib")
need imageio || pkgs+=("imageio")
need imageio_ffmpeg || pkgs+=("imageio-ffmpeg")
# Remote client (vppwalker.remote): same minor as the zenoh crate of zenoh-bridge (~1.10).
# (the module has no __version__; ask the installed distribution)
"$PY" -c "import sys, importlib.metadata as m; sys.exit(not m.version('eclipse-zenoh').startswith('1.10.'))" 2>/dev/null || pkgs+=("eclipse-zenoh==1.10.*")
if [ -z "${VPP_LEAN:-}" ]; then
    # SB3 pulls torch; PyPI has only the CUDA build (no CPU-only torch on PyPI): ~2 min, 5.5 GB.
    need stable_baselines3 || pkgs+=("stable-baselines3==2.9.*" "tensorboard")
fi
if [ ${#pkgs[@]} -gt 0 ]; then
    echo "== pip install ${pkgs[*]}" >&2
    "$PY" -m pip install -q --disable-pip-version-check "${pkgs[@]}" >&2
fi

# The test venv's build: `test-hooks` adds `_core._panic_for_tests` for the panic-guard test of
# py-gym/tests/test_errors.py (a `pip install ./py-gym` has no test hooks).
echo "== maturin develop --release --features test-hooks (py-gym)" >&2
export PYO3_PYTHON="$PWD/$PY"
(cd py-gym && "$VIRTUAL_ENV/bin/maturin" develop --release --features test-hooks --quiet >&2)
echo "$PWD/$PY"
