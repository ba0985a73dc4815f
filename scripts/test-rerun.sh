#!/usr/bin/env bash
# The rerun recording's stage of scripts/test.sh (issue #18): the `rerun`
# cargo feature built and its tests run, the Rust decoder's (tests/cli.rs)
# and the rerun Python SDK's and viewer's (python/tests/test_rerun.py, with
# rerun-sdk 0.36.3, which scripts/setup.sh installs). The feature's
# dependency tree is large: its cold build is most of this stage's time
# (PLATFORM-NOTES.md, "rerun"), in the `rerun-test` profile (opt-level 1,
# Cargo.toml) to keep it short; SERVOCELL_SKIP_RERUN=1 skips the stage.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ "${SERVOCELL_SKIP_RERUN:-0}" = 1 ]; then
  echo "test-rerun.sh: skipped (SERVOCELL_SKIP_RERUN=1)"
  exit 0
fi
cargo test --profile rerun-test --features rerun --test cli rerun
if ! python3 -c "import rerun" 2>/dev/null; then
  echo "test-rerun.sh: the rerun Python SDK is not installed: run scripts/setup.sh" >&2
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
