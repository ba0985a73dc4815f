#!/usr/bin/env bash
# The README's test command (what CI runs after scripts/setup.sh): the
# architecture's layering check, cargo's tests of the crate and of the
# user-crate example, the library docs without warnings, and the examples
# run end to end.
set -euo pipefail
cd "$(dirname "$0")/.."

python3 scripts/check_layers.py
python3 scripts/check_layers.py --self-test

cargo test --release --workspace

RUSTDOCFLAGS="-D warnings" cargo doc --release --no-deps --lib -q

scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
cargo run --release -q --example custom_law -- "$scratch/custom-law"
cargo run --release -q --example step_cell -- "$scratch/step-cell" | tail -n 4
echo "test.sh: layering, cargo tests, docs and examples passed"
