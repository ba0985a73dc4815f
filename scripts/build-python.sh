#!/usr/bin/env bash
# Builds the Python package's wheel (python/: PyO3 + maturin, abi3 for
# CPython >= 3.9) with the `servocell` binary inside it, and prints the
# wheel's path on the last line of its output.
#
# Both come from one compiled tree: the binary is `cargo build --release`'s
# own, and maturin builds the extension in the same release profile, into the
# same target/ folder, with the same features (Cargo.toml turns on what the
# extension's dependencies need), so neither build recompiles a shared
# crate and a later `cargo build --release` is all Fresh
# (scripts/check-one-build.sh checks it).
#
#   scripts/build-python.sh [--out DIR]    (default target/wheels)
#   scripts/build-python.sh --tools        only install maturin and patchelf
#                                          if missing (scripts/setup.sh
#                                          does it before its other pips)
set -euo pipefail
cd "$(dirname "$0")/.."

out=target/wheels
tools_only=0
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=${2:?--out needs a folder}; shift 2 ;;
    --tools) tools_only=1; shift ;;
    *) echo "build-python.sh: unknown argument '$1' (expected --out DIR or --tools)" >&2; exit 2 ;;
  esac
done

# maturin, and patchelf for its auditwheel repair: the extension's shared
# libraries (fontconfig, freetype, libpng) go into the wheel, which gets a
# manylinux tag. The bundled binary uses the system's (scripts/setup.sh
# installs them).
if ! command -v maturin >/dev/null 2>&1 || ! command -v patchelf >/dev/null 2>&1; then
  echo "build-python.sh: installing maturin and patchelf (PyPI)" >&2
  python3 -m pip install -q --root-user-action=ignore --disable-pip-version-check "maturin>=1.16,<2" patchelf >&2
fi
[ "$tools_only" -eq 0 ] || exit 0

# The binary the wheel carries (python/servocell/bin/ is not tracked).
# (The JSON messages go to the pipe, cargo's progress and diagnostics to
# stderr: one build.)
binary=$(cargo build --release --bin servocell --message-format=json-render-diagnostics \
  | python3 -c 'import json, sys
paths = [m["executable"] for m in map(json.loads, sys.stdin)
         if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == "servocell"]
print(paths[-1])')
mkdir -p python/servocell/bin
cp "$binary" python/servocell/bin/servocell.tmp
mv python/servocell/bin/servocell.tmp python/servocell/bin/servocell

# maturin's repair patches the extension in place, and cargo's copy in
# target/release/deps is the same file (a hard link): a build with no Rust
# change would then hand maturin an extension that already names the
# wheel's renamed libraries, which it cannot repair. Such a file is removed,
# so cargo links it again.
extension=target/release/deps/lib_servocell.so
if [ -e "$extension" ] && readelf -d "$extension" | grep -Eq 'NEEDED.*-[0-9a-f]{8}\.so'; then
  rm -f "$extension" target/maturin/lib_servocell.so
fi

rm -rf "$out.tmp"
maturin build --release --manifest-path python/Cargo.toml --out "$out.tmp" >&2
mkdir -p "$out"
wheel=$(ls "$out.tmp"/*.whl)
mv "$wheel" "$out/"
rm -rf "$out.tmp"
echo "$out/$(basename "$wheel")"
