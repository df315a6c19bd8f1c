#!/usr/bin/env bash
# Runs every test of the project from a clean clone: formatting, lints, the Rust test suite.
# (Python and network tests join here as those parts arrive.)
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy -D warnings"
cargo clippy --workspace --all-targets --release -- -D warnings
echo "== cargo test (release-optimised test profile)"
cargo test --workspace --release
