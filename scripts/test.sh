#!/usr/bin/env bash
# The README's test command (`scripts/setup.sh && scripts/test.sh`, what CI
# runs). It first installs what only the tests need (`scripts/setup.sh
# --tests`: the robot test data, the Python package built from this
# checkout, pytest, Ray, rerun-sdk, Chromium, Slurm, the deploy check's
# tools), then runs, each as a timed stage:
#
#   layers     the architecture's layering check and its self-test
#   cargo      cargo's tests of the workspace (the crate, with its integration
#              tests in one binary, its unit tests unoptimised; the
#              user-crate example; the fuzzer)
#   docs       the library docs without warnings
#   lint       rustfmt's check and clippy on every target, warnings as errors
#   book       the user guide's structure and links (its Rust samples are
#              doctests, run by the cargo stage)
#   pytest     the Python package's tests, side by side with
#     examples   the examples end to end
#     benchmark  `servocell benchmark --quick` through the full loop, its
#                page checked in headless Chromium, and the page's own test
#     wheel      the wheel in a fresh virtualenv with no cargo on PATH
#     slurm      the cluster files on a one-node Slurm (scripts/test-slurm.sh)
#     deploy     the Kubernetes manifests validated, the Dockerfile linted
#   package    `cargo package` and `cargo install --path .` run from another
#              folder on every shipped scenario
#   fuzz       1,200 fuzzed inputs, a child per core at once
#   rerun      the rerun recording's stage (scripts/test-rerun.sh)
#
# and prints how long each took and how many cores it kept busy.
# SERVOCELL_SKIP_RERUN=1, SERVOCELL_SKIP_SLURM=1
# and SERVOCELL_SKIP_DEPLOY_CHECK=1 skip their stages.
set -euo pipefail
cd "$(dirname "$0")/.."

# The machine's busy jiffies (every state but idle and iowait) and all of
# them, summed over its cores, from /proc/stat's first line.
cpu_jiffies() {
  awk '/^cpu / { total = 0; for (i = 2; i <= NF; i++) total += $i; print total - $5 - $6, total; exit }' /proc/stat
}
timings=()
stage() {
  local name=$1
  shift
  local start=$SECONDS busy0 total0 busy1 total1
  read -r busy0 total0 < <(cpu_jiffies)
  echo "test.sh: ---- $name"
  "$@"
  read -r busy1 total1 < <(cpu_jiffies)
  # How many of the cores the stage kept busy on average: where running
  # stages side by side could gain.
  local cores
  cores=$(awk -v b=$((busy1 - busy0)) -v t=$((total1 - total0)) -v n="$(nproc)" 'BEGIN { printf "%.1f", (t > 0) ? n * b / t : 0 }')
  timings+=("$(printf '  %-9s %5d s  %s of %d cores busy' "$name" $((SECONDS - start)) "$cores" "$(nproc)")")
  echo "test.sh: ---- $name done in $((SECONDS - start)) s ($cores of $(nproc) cores busy)"
}

layers() {
  python3 scripts/check_layers.py
  python3 scripts/check_layers.py --self-test
}

cargo_tests() {
  # What `cargo test --release --workspace --exclude servocell-python`
  # builds and runs (the Python extension, a pyo3 cdylib, cannot link a
  # test binary: its tests are pytest's, below), in five calls so that one
  # unit differs: servocell's unit tests are compiled unoptimised. Their
  # harness is the whole crate compiled again, for 106 tests that run in
  # a second: 14 s to build and 8 s to run at opt-level 0, against 64 s
  # and 1 s at 3 (the same results: Rust does not reorder floating
  # point). The other calls' units are the one call's, shared crates and
  # features alike (checked with cargo's --unit-graph).
  local workspace=(--workspace --exclude servocell-python)
  cargo test --release -p servocell --bins --test integration
  cargo build --release -p servocell --examples
  cargo test --release "${workspace[@]}" --exclude servocell
  cargo test --release -p servocell --doc
  cargo test --release -p servocell --lib --config 'profile.release.package.servocell.opt-level=0'
}

docs() {
  RUSTDOCFLAGS="-D warnings" cargo doc --release --no-deps --lib -q
}

lint() {
  # After the docs: clippy reuses the dependencies' metadata they built.
  cargo fmt --all --check
  cargo clippy --release -q --all-targets --workspace --exclude servocell-python -- -D warnings
}

examples() {
  cargo run --release -q --example custom_law -- "$scratch/custom-law"
  cargo run --release -q --example step_cell -- "$scratch/step-cell" | tail -n 4
  cargo run --release -q --example benchmark_law -- "$scratch/benchmark-law"
  cargo run --release -q --example camera_effects -- "$scratch/camera-effects"
  cargo run --release -q --example apriltags -- "$scratch/apriltags"
  # A textured plane in the cell ([[planes]]): the run converges.
  cargo run --release -q -- run examples/poster/poster.toml --out "$scratch/poster" | tail -n 3
  python3 -c 'import json, sys; sys.exit(0 if json.load(open(sys.argv[1]))["converged"] else "the poster run did not converge")' "$scratch/poster/summary.json"
  # The stereo task on a tool tag, its target taught by showing.
  cargo run --release -q -- run examples/stereo-tags/stereo-tags.toml --out "$scratch/stereo-tags" | tail -n 3
  python3 -c 'import json, sys; sys.exit(0 if json.load(open(sys.argv[1]))["converged"] else "the stereo-tags run did not converge")' "$scratch/stereo-tags/summary.json"
}

benchmark_quick() {
  # The quick suite, every built-in law, through the full loop; its page in
  # a headless Chromium (no console error, every law and task shown, the
  # tables sort); the page's own pass/fail cases.
  cargo run --release -q -- benchmark --quick --out "$scratch/benchmark"
  python3 scripts/check-benchmark-page.py "$scratch/benchmark"
  python3 scripts/check-benchmark-page.py "$scratch/benchmark-law"
  scripts/test-benchmark-page.sh
}

pytest_suite() {
  # Against the servocell binary of this checkout (the tests ask cargo for
  # it: a no-op build after cargo test). Exit code 5 (no tests collected) is
  # a failure, not a pass.
  local status=0
  python3 -m pytest -q -p no:cacheprovider python/tests || status=$?
  if [ "$status" -eq 5 ]; then
    echo "test.sh: pytest collected no tests in python/tests" >&2
    return 1
  fi
  return "$status"
}

fuzz() {
  # The fuzzing harness (issues #12, #25): scenario files, --set, URDFs,
  # PNGs, calibration files, lenses, journals and case files,
  # each input in a child process, one per core at once. A fixed seed and a
  # fixed number of inputs make the set of inputs the same on every machine
  # (26 s here); the time limit only cuts it short on a slow one.
  FUZZ_ARGS="--max-inputs ${FUZZ_INPUTS:-1200}" scripts/fuzz.sh "${FUZZ_SECONDS:-120}"
}

# Runs the stages that compile nothing and keep little more than one core
# busy each (a Python test waits on Ray, a browser, a child process) in
# two lanes side by side: pytest, its output kept until it ends, beside
# the examples, the benchmark, the wheel, Slurm and the deploy files
# (about 80 s each alone). Their cargo calls find nothing to build: the
# cargo stage built every binary they run. Both lanes run to their end;
# the stages' "cores busy" is then the machine's, for the two at once.
pytest_lane() {
  stage pytest pytest_suite
}
others_lane() {
  stage examples examples
  stage benchmark benchmark_quick
  stage wheel scripts/test-wheel.sh
  stage slurm scripts/test-slurm.sh
  stage deploy scripts/check-deploy.sh
}
# in_lane NAME: runs NAME_lane in a subshell, its stages' timings into
# $scratch/NAME.timings for the parent to read.
in_lane() {
  timings=()
  "$1_lane"
  printf '%s\n' "${timings[@]}" > "$scratch/$1.timings"
}
side_by_side() {
  local others_status=0 pytest_status=0 others start=$SECONDS
  echo "test.sh: ---- pytest beside examples, benchmark, wheel, slurm and deploy (pytest's output when it ends)"
  (in_lane pytest) > "$scratch/pytest.log" 2>&1 &
  local pytest=$!
  (in_lane others) &
  others=$!
  wait "$others" || others_status=$?
  wait "$pytest" || pytest_status=$?
  sed 's/^/  pytest: /' "$scratch/pytest.log"
  local lane
  for lane in others pytest; do
    [ ! -f "$scratch/$lane.timings" ] || mapfile -t -O "${#timings[@]}" timings < "$scratch/$lane.timings"
  done
  timings+=("$(printf '  %-9s %5d s  (the two lanes above, side by side)' both $((SECONDS - start)))")
  if [ "$others_status" -ne 0 ] || [ "$pytest_status" -ne 0 ]; then
    echo "test.sh: failed side by side: examples to deploy exit $others_status, pytest exit $pytest_status" >&2
    exit 1
  fi
}

scratch=$(mktemp -d)
# A lane still running when the script stops ends first.
trap 'wait; rm -rf "$scratch"' EXIT

stage setup scripts/setup.sh --tests
stage layers layers
stage cargo cargo_tests
stage docs docs
stage lint lint
stage book python3 scripts/check-book.py
side_by_side
stage package scripts/test-package.sh
stage fuzz fuzz
# Last: it compiles rerun's own crates, and servocell again with the
# feature.
stage rerun scripts/test-rerun.sh

echo "test.sh: where the time went ($(nproc) cores, $(lscpu | sed -n 's/^Model name: *//p' | head -1)):"
printf '%s\n' "${timings[@]}"
echo "test.sh: layering, cargo tests, docs, examples, Python tests, the wheel, the package, fuzzing, Slurm, the deploy files and the rerun recording passed"
