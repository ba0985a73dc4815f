#!/usr/bin/env bash
# The fuzzing harness of issue #12 (fuzz/src/main.rs says what it does):
# builds servocell and servocell-fuzz in release, then runs the harness for
# SECONDS (default 60) with a fixed seed on the freshly built binary.
#   scripts/fuzz.sh [SECONDS]
# Environment: FUZZ_SEED (default 12), FUZZ_CORPUS_OUT (default
# target/fuzz-failures), CARGO_TARGET_DIR (default target), FUZZ_ARGS (more
# flags, e.g. "--targets png --timeout 10"), CARGO_CMD (default cargo; e.g.
# "flock /tmp/cargo.lock cargo" to take a shared build lock for the builds only).
# Exit code: 0 with no failures, 1 with failures (each saved under the
# corpus folder with its input and cmd.sh), 2 for bad usage.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds="${1:-60}"
seed="${FUZZ_SEED:-12}"
target_dir="${CARGO_TARGET_DIR:-target}"
corpus="${FUZZ_CORPUS_OUT:-$target_dir/fuzz-failures}"

cargo_cmd="${CARGO_CMD:-cargo}"
# shellcheck disable=SC2086
$cargo_cmd build --release --bin servocell -p servocell
# A private copy of the binary, taken right after its build, so a build
# running elsewhere in the same target folder cannot swap it mid-run.
bin_copy="$(mktemp "${TMPDIR:-/tmp}/servocell-fuzz-bin.XXXXXX")"
trap 'rm -f "$bin_copy"' EXIT
cp "$target_dir/release/servocell" "$bin_copy"
chmod 755 "$bin_copy"
# shellcheck disable=SC2086
$cargo_cmd build --release -p servocell-fuzz

# shellcheck disable=SC2086
"$target_dir/release/servocell-fuzz" --bin "$bin_copy" --seconds "$seconds" --seed "$seed" \
    --corpus-out "$corpus" --root . ${FUZZ_ARGS:-}
