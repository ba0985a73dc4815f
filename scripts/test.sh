#!/usr/bin/env bash
# The README's test command (what CI runs after scripts/setup.sh): the
# architecture's layering check, cargo's tests of the workspace (the crate,
# the user-crate example, the fuzzer), the library docs without warnings,
# the examples end to end, the Python package's pytest suite, a minute
# of fuzzing, and the rerun recording's stage (scripts/test-rerun.sh).
set -euo pipefail
cd "$(dirname "$0")/.."

python3 scripts/check_layers.py
python3 scripts/check_layers.py --self-test

# The Python extension (a pyo3 cdylib) cannot link a test binary: its
# tests are pytest's, below.
cargo test --release --workspace --exclude servocell-python

RUSTDOCFLAGS="-D warnings" cargo doc --release --no-deps --lib -q

scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
cargo run --release -q --example custom_law -- "$scratch/custom-law"
cargo run --release -q --example step_cell -- "$scratch/step-cell" | tail -n 4
# The Python package's tests (installed by scripts/setup.sh), against the
# servocell binary of this checkout (the tests ask cargo for it: a no-op
# build after cargo test). Exit code 5 (no tests collected) is a failure,
# not a pass.
if ! python3 -c "import servocell" 2>/dev/null; then
  echo "test.sh: the servocell Python package is not installed: run scripts/setup.sh" >&2
  exit 1
fi
status=0
python3 -m pytest -q -p no:cacheprovider python/tests || status=$?
if [ "$status" -eq 5 ]; then
  echo "test.sh: pytest collected no tests in python/tests" >&2
  exit 1
elif [ "$status" -ne 0 ]; then
  exit "$status"
fi
# The fuzzing harness (issue #12): scenario files, --set, URDFs and PNGs,
# each input in a child process. A fixed seed and a fixed number of inputs
# make the set of inputs the same on every machine (about a minute here);
# the time limit only cuts it short on a slow one.
FUZZ_ARGS="--max-inputs ${FUZZ_INPUTS:-1200}" scripts/fuzz.sh "${FUZZ_SECONDS:-120}"
# The rerun recording (issue #18): a stage of its own, last, since it
# rebuilds the crate with the `rerun` feature and its large dependency tree
# (SERVOCELL_SKIP_RERUN=1 skips it).
scripts/test-rerun.sh
echo "test.sh: layering, cargo tests, docs, examples, Python tests, fuzzing and the rerun recording passed"
