#!/usr/bin/env bash
# The README's test command (what CI runs after scripts/setup.sh): the
# architecture's layering check, cargo's tests of the workspace (the crate,
# the user-crate example, the fuzzer), the library docs without warnings,
# the examples end to end, and a minute of fuzzing.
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
# The fuzzing harness for a bounded time (issue #12): scenario files, --set,
# URDFs and PNGs, each input in a child process.
scripts/fuzz.sh "${FUZZ_SECONDS:-60}"
echo "test.sh: layering, cargo tests, docs, examples and fuzzing passed"
