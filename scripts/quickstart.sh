#!/usr/bin/env bash
# The main job, for a new user: walk the default gait, print its metrics beside the paper's
# values, and draw the paper's figures and animations for the default, IP and non-IP gaits into
# out/quickstart/. Builds what it needs (release binaries; a lean Python venv without torch).
#
#   bash scripts/quickstart.sh [--seconds 20] [--out out/quickstart]
#
# --seconds shortens every walk (the tests run it with short walks; 10 s or more gives metrics).
# $VPP_BIN, if set, is used instead of building the `vpp` binary with `cargo run`.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=20
out=out/quickstart
while [ $# -gt 0 ]; do
    case "$1" in
        --seconds) seconds="$2"; shift 2 ;;
        --out) out="$2"; shift 2 ;;
        -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
        *) echo "quickstart.sh: unknown argument '$1' (try --help)" >&2; exit 2 ;;
    esac
done

echo "== the default gait (${seconds} s) beside the paper"
if [ -n "${VPP_BIN:-}" ]; then
    "$VPP_BIN" evaluate --seconds "$seconds"
else
    cargo run --release --quiet --bin vpp -- evaluate --seconds "$seconds"
fi
echo
echo "== figures and animations (Python package, lean venv)"
PY=$(VPP_LEAN=1 bash scripts/python-env.sh | tail -1)
"$PY" examples/reproduce_paper.py "$out" --seconds "$seconds"
echo "open $out/fig2_default.png (Fig. 2) and $out/gait_default.gif"
