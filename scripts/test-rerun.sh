#!/usr/bin/env bash
# The rerun recording's stage of scripts/test.sh (issue #18): the `rerun`
# cargo feature built and its tests run, the Rust decoder's
# (tests/rerun.rs, a test binary built only with the feature) and the
# rerun Python SDK's and viewer's (python/tests/test_rerun.py, with
# rerun-sdk 0.36.3, which scripts/setup.sh --tests installs).
# SERVOCELL_SKIP_RERUN=1 skips it.
#
# The feature's tree is 458 crates against the default build's 191. It is
# built into the workspace's target/ in the release profile, on top of
# the cargo stage's build: Cargo.toml turns on in every build the features
# that rerun's crates turn on in the crates the default build shares, so
# those (the physics, the renderer, the proc macros) are reused as they
# are, optimised, and only rerun's own crates and servocell are compiled
# here. Those are given a profile of their own (written below, passed
# with --config, which changes no other crate's fingerprint): unoptimised,
# rerun's crates in 256 codegen units. The tests' recordings are short and
# their loops run in the optimised physics and renderer: servocell and a
# test binary built in 28 s here, against 68 s at opt-level 1, for tests
# that took 1.3 s longer (2.8 s against 1.5). The tests are a binary of
# their own (tests/rerun.rs, 3 s to build), not the integration tests
# compiled again with the feature (28 s).
set -euo pipefail
cd "$(dirname "$0")/.."

if [ "${SERVOCELL_SKIP_RERUN:-0}" = 1 ]; then
  echo "test-rerun.sh: skipped (SERVOCELL_SKIP_RERUN=1)"
  exit 0
fi

# The same packages as the cargo stage's `cargo test` (so the same
# features for the crates they share), with the feature.
packages=(--workspace --exclude servocell-python)
selection=(--release "${packages[@]}" --features servocell/rerun)

target_dir=$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')
mkdir -p "$target_dir"
profile="$target_dir/rerun-profile.toml"
tree() {
  cargo tree "${packages[@]}" "$@" -e normal,build --prefix none -f '{p}' \
    | sed -n 's/^\([^ ]*\) v\([^ ]*\).*/\1@\2/p' | sort -u
}
default_packages=$(tree)
rerun_packages=$(tree --features servocell/rerun)
{
  echo "# Written by scripts/test-rerun.sh: the profile of the crates the rerun feature builds anew."
  echo "[profile.release.package.servocell]"
  echo "opt-level = 0"
  comm -13 <(printf '%s\n' "$default_packages") <(printf '%s\n' "$rerun_packages") | while read -r package; do
    printf '[profile.release.package."%s"]\nopt-level = 0\ncodegen-units = 256\n' "$package"
  done
} > "$profile.tmp"
mv "$profile.tmp" "$profile"
echo "test-rerun.sh: servocell and the $(grep -c '^codegen-units' "$profile") crates only the feature builds, unoptimised ($profile)"

cargo test "${selection[@]}" --config "$profile" --test rerun

if ! python3 -c "import rerun" 2>/dev/null; then
  echo "test-rerun.sh: the rerun Python SDK is not installed: run scripts/setup.sh --tests" >&2
  exit 1
fi
# The binary with the feature, the one the tests above ran, as
# cargo reports it (a build with nothing left to compile).
bin=$(cargo test "${selection[@]}" --config "$profile" --test rerun --no-run --message-format=json-render-diagnostics \
  | python3 -c 'import json, sys
paths = [m["executable"] for m in map(json.loads, sys.stdin)
         if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == "servocell"
         and "bin" in m["target"]["kind"]]
print(paths[-1])')
SERVOCELL_RERUN_BIN="$bin" python3 -m pytest -q -p no:cacheprovider -rs python/tests/test_rerun.py
# The test build linked its binary to target/release/servocell: link the
# default build's back (after the cargo stage, nothing to compile).
cargo build --release -q --bin servocell
echo "test-rerun.sh: the rerun recording's tests passed"
