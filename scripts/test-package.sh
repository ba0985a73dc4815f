#!/usr/bin/env bash
# The package's test stage of scripts/test.sh (issue #23): the crate is
# ready to publish (nothing is uploaded) and installs as a user would.
#
# 1. `cargo package` makes the .crate from Cargo.toml's include list, with
#    its metadata and licence files; the package is verified by checking
#    what it holds (the unpacked .crate: every file the library and the
#    binary embed must be in it, or include_str! fails) in release, in this
#    checkout's target folder so that the dependencies are not compiled
#    again (cargo package's own verification builds the whole tree in the
#    dev profile; a release build of the unpacked crate would compile
#    servocell a second time, about 4 minutes on 2 cores, for the same
#    proof: nothing in src reads the checkout at run time).
# 2. `cargo install --path .` (a copy of the release build) runs the default
#    job from a folder outside the checkout.
# 3. The installed binary runs every shipped scenario by name, briefly
#    (the stock robots' scenarios find pybullet_data through
#    SERVOCELL_PACKAGE_PATH, as the README says), and the quick benchmark.
# 4. The Python package's sdist builds.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
cd "$repo"
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT

version=$(cargo metadata --no-deps --format-version 1 | python3 -c 'import json, sys
print(next(p["version"] for p in json.load(sys.stdin)["packages"] if p["name"] == "servocell"))')
# --allow-dirty: the stage checks what the package holds, committed or not.
cargo package -q --no-verify --allow-dirty -p servocell
crate=target/package/servocell-$version.crate
listed=$(tar tzf "$crate")
for needed in Cargo.toml Cargo.lock LICENSE-MIT LICENSE-APACHE README.md src/main.rs src/lib.rs \
  shaders/scene.wgsl urdf/servocell_arm.urdf assets/default.toml assets/stereo.toml assets/wrist.toml; do
  if ! grep -qx "servocell-$version/$needed" <<< "$listed"; then
    echo "test-package.sh: $crate lacks $needed" >&2
    exit 1
  fi
done
echo "test-package.sh: $crate holds $(wc -l <<< "$listed") files, $(du -k "$crate" | cut -f1) KiB"
tar xzf "$crate" -C "$scratch"

if grep -rq CARGO_MANIFEST_DIR src; then
  echo "test-package.sh: src reads CARGO_MANIFEST_DIR: check the unpacked crate by building and running it instead" >&2
  exit 1
fi
CARGO_TARGET_DIR="$repo/target" cargo check -q --locked --release --all-targets --manifest-path "$scratch/servocell-$version/Cargo.toml"
cargo install -q --locked --path . --target-dir "$repo/target" --root "$scratch/installed"
installed="$scratch/installed/bin/servocell"

mkdir "$scratch/elsewhere"
cd "$scratch/elsewhere"
"$installed" run --set task.duration_s=1 --out default-run > /dev/null
test -f default-run/summary.json
rm -rf default-run
SERVOCELL_PACKAGE_PATH=${SERVOCELL_PACKAGE_PATH:-$(python3 -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')}
export SERVOCELL_PACKAGE_PATH
names=$(grep -o '("[a-z0-9-]*", include_str!' "$repo/src/scenario/mod.rs" | cut -d'"' -f2)
for name in $names; do
  "$installed" run "$name" --set task.duration_s=0.5 --out "run-$name" > /dev/null
  test -f "run-$name/summary.json"
done
# The benchmark's suites and task files are carried too.
"$installed" benchmark --quick --mode kinematic --out bench > /dev/null
test -f bench/index.html
echo "test-package.sh: the installed binary ran the default job, the shipped scenarios ($(echo $names)) and the quick benchmark from $PWD"

cd "$repo"
python3 -m pip install -q --root-user-action=ignore --disable-pip-version-check "maturin>=1.16,<2"
maturin sdist --manifest-path python/Cargo.toml --out "$scratch/sdist" > /dev/null 2>&1 || maturin sdist --manifest-path python/Cargo.toml --out "$scratch/sdist"
echo "test-package.sh: the Python sdist builds ($(basename "$(ls "$scratch"/sdist/*.tar.gz)"))"
