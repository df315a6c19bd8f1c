#!/usr/bin/env bash
# Runs every test of the project from a clean clone: formatting, lints, the Rust test suite.
# Then the Python package (including the Zenoh remote client against vpp-bridge): scripts/python-env.sh builds it into .venv (release), pytest runs
# py-gym/tests. VPP_LEAN=1 skips installing stable-baselines3/torch (their tests then skip).
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy -D warnings"
cargo clippy --workspace --all-targets --release -- -D warnings
echo "== cargo test (release-optimised test profile)"
cargo test --workspace --release
# cargo test has just built the release binaries vpp and vpp-bridge (their integration tests
# run them); a separate `cargo build -p ...` would rebuild the dependencies with another feature
# set for minutes. py-gym/tests/test_reproduce.py and test_remote.py use these.
for bin in vpp vpp-bridge; do
    if [ ! -x "target/release/$bin" ]; then
        echo "target/release/$bin missing after cargo test --workspace --release" >&2
        exit 1
    fi
done

echo "== python env + maturin develop --release"
PY=$(bash scripts/python-env.sh | tail -1)
echo "== pytest py-gym/tests"
set +e
# The remote tests start vpp-bridge servers on free loopback ports and the reproduce test runs
# vpp; require both binaries here (elsewhere those tests skip without them).
VPP_REQUIRE_BRIDGE=1 VPP_REQUIRE_BINARIES=1 "$PY" -m pytest -q py-gym/tests
rc=$?
set -e
# 5 = no tests collected: not a failure of this script.
if [ "$rc" -ne 0 ] && [ "$rc" -ne 5 ]; then
    exit "$rc"
fi
