#!/usr/bin/env bash
# The rerun recording's stage of scripts/test.sh (issue #18): the `rerun`
# cargo feature built and its tests run, the Rust decoder's (tests/integration/cli.rs)
# and the rerun Python SDK's and viewer's (python/tests/test_rerun.py, with
# rerun-sdk 0.36.3, which scripts/setup.sh --tests installs). The feature's
# dependency tree is large: its cold build is most of this stage's time
# (PLATFORM-NOTES.md, "rerun"), in the `rerun-test` profile (unoptimised
# but for the loop's own crates, Cargo.toml) to keep it short: 6 min 56 s
# cold on the project's 2-core machine; SERVOCELL_SKIP_RERUN=1 skips the
# stage.
#
# That tree (458 crates against the default build's 191) is built
# once and kept in a target folder outside the checkout,
# $SERVOCELL_RERUN_TARGET (default ~/.cache/servocell/target-rerun), so a
# later run on the same machine, from any clone, compiles only servocell.
# Cargo's fingerprints keep it correct; servocell's own files in it are
# rewritten in place, so it does not grow from run to run. A lock keeps two
# runs from building in it at once.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ "${SERVOCELL_SKIP_RERUN:-0}" = 1 ]; then
  echo "test-rerun.sh: skipped (SERVOCELL_SKIP_RERUN=1)"
  exit 0
fi
export CARGO_TARGET_DIR="${SERVOCELL_RERUN_TARGET:-${XDG_CACHE_HOME:-$HOME/.cache}/servocell/target-rerun}"
mkdir -p "$CARGO_TARGET_DIR"
exec 9> "$CARGO_TARGET_DIR/.servocell-test-rerun.lock"
flock 9
cached=$([ -d "$CARGO_TARGET_DIR/rerun-test" ] && echo "kept" || echo "new")
echo "test-rerun.sh: the rerun tree in $CARGO_TARGET_DIR ($cached)"
cargo test --profile rerun-test --features rerun --test integration -- rerun
if ! python3 -c "import rerun" 2>/dev/null; then
  echo "test-rerun.sh: the rerun Python SDK is not installed: run scripts/setup.sh --tests" >&2
  exit 1
fi
# The binary with the feature, as cargo reports it (a no-op build after the
# test above).
bin=$(cargo build --profile rerun-test --features rerun --bin servocell --message-format=json-render-diagnostics \
  | python3 -c 'import json, sys
paths = [m["executable"] for m in map(json.loads, sys.stdin)
         if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == "servocell"]
print(paths[-1])')
SERVOCELL_RERUN_BIN="$bin" python3 -m pytest -q -p no:cacheprovider -rs python/tests/test_rerun.py
echo "test-rerun.sh: the rerun recording's tests passed"
