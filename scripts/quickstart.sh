#!/usr/bin/env bash
# The main job, for a new user: walk the default gait, print its metrics beside the paper's
# values, and draw the paper's figures and animations for the default, IP and non-IP gaits into
# out/quickstart/. Builds what it needs (release binaries; a lean Python venv without torch).
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== the default gait (20 s) beside the paper"
cargo run --release --quiet --bin vpp -- evaluate --seconds 20
echo
echo "== figures and animations (Python package, lean venv)"
PY=$(VPP_LEAN=1 bash scripts/python-env.sh | tail -1)
"$PY" examples/reproduce_paper.py out/quickstart
echo "open out/quickstart/fig2_default.png (Fig. 2) and out/quickstart/gait_default.gif"
