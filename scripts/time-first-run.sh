#!/usr/bin/env bash
# Times what a newcomer's first command costs (issue #23): a clean clone of
# this repository's HEAD into a scratch folder, then the README's first
# command, `scripts/setup.sh && cargo run --release`, with a cargo home of
# its own (an empty registry and no compiled crates, as on a fresh
# machine; the toolchain is the machine's). Prints the elapsed time of each
# part and the whole, and leaves nothing behind.
#
#   scripts/time-first-run.sh            the first command
#   scripts/time-first-run.sh --tests    the second one instead, the test
#                                        command (`scripts/setup.sh &&
#                                        scripts/test.sh`, what CI runs), cold
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
tests=0
case "${1:-}" in
  "") ;;
  --tests) tests=1 ;;
  *) echo "time-first-run.sh: unknown argument '$1' (expected --tests or nothing)" >&2; exit 2 ;;
esac
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
git clone -q "$repo" "$scratch/servocell"
export CARGO_HOME="$scratch/cargo-home"
mkdir -p "$CARGO_HOME"
# The toolchain's proxies stay on PATH; only the registry and the build
# caches are new.
cd "$scratch/servocell"
seconds() { date +%s.%N; }
elapsed() { python3 -c "import sys; s = float(sys.argv[2]) - float(sys.argv[1]); print(f'{int(s // 60)} min {s % 60:04.1f} s')" "$1" "$2"; }
start=$(seconds)
scripts/setup.sh
after_setup=$(seconds)
machine="$(nproc) cores, $(lscpu | sed -n 's/^Model name: *//p' | head -1)"
if [ "$tests" -eq 0 ]; then
  cargo run --release
  done_at=$(seconds)
  echo "time-first-run: setup $(elapsed "$start" "$after_setup"), cargo run --release $(elapsed "$after_setup" "$done_at"), first command $(elapsed "$start" "$done_at") ($machine)"
else
  scripts/test.sh
  done_at=$(seconds)
  echo "time-first-run: setup $(elapsed "$start" "$after_setup"), scripts/test.sh $(elapsed "$after_setup" "$done_at"), test command $(elapsed "$start" "$done_at") ($machine)"
fi
