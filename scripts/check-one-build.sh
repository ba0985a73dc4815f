#!/usr/bin/env bash
# Checks that the binary and the Python package are one compiled tree
# (issue #23): after `cargo build --release` and the wheel's build
# (scripts/build-python.sh, maturin in the same profile and target folder),
# a second `cargo build --release -v` compiles nothing: every line it prints
# about a crate is `Fresh`. Prints the lines that are not, and fails on any.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
scripts/build-python.sh > /dev/null
log=$(mktemp)
trap 'rm -f "$log"' EXIT
cargo build --release -v 2> "$log"
fresh=$(grep -c '^ *Fresh ' "$log" || true)
rebuilt=$(grep -E '^ *(Compiling|Running|Dirty) ' "$log" || true)
if [ -n "$rebuilt" ]; then
  echo "check-one-build.sh: the Python package's build left crates to recompile:" >&2
  printf '%s\n' "$rebuilt" | head -n 40 >&2
  exit 1
fi
echo "check-one-build.sh: cargo build --release -v after the wheel's build: $fresh Fresh lines, nothing compiled"
