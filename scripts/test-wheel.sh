#!/usr/bin/env bash
# The wheel's test stage of scripts/test.sh (issue #23): the wheel that
# `scripts/setup.sh --tests` built (scripts/build-python.sh: abi3, with the
# servocell binary inside) installed into a fresh virtualenv and used from a
# folder outside the checkout with no cargo on PATH, as a Python user with
# no Rust toolchain would: the quick start, the console script, `python -m
# servocell` and the Ray driver's binary lookup.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
wheel=$(ls -t "$repo"/target/wheels/servocell-*.whl 2>/dev/null | head -n 1 || true)
if [ -z "$wheel" ]; then
  echo "test-wheel.sh: no wheel under target/wheels: run scripts/setup.sh --tests (or scripts/build-python.sh)" >&2
  exit 1
fi
case "$(basename "$wheel")" in
  *-cp39-abi3-*) ;;
  *) echo "test-wheel.sh: $(basename "$wheel") is not an abi3 wheel for CPython >= 3.9" >&2; exit 1 ;;
esac
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT

python3 -m venv "$scratch/venv"
# PATH without any folder that holds cargo or rustc.
clean_path="$scratch/venv/bin"
IFS=: read -r -a entries <<< "$PATH"
for entry in "${entries[@]}"; do
  [ -n "$entry" ] && [ ! -e "$entry/cargo" ] && [ ! -e "$entry/rustc" ] && clean_path="$clean_path:$entry"
done
export PATH="$clean_path"
unset SERVOCELL_BIN CARGO_HOME RUSTUP_HOME VIRTUAL_ENV
if command -v cargo >/dev/null 2>&1 || command -v rustc >/dev/null 2>&1; then
  echo "test-wheel.sh: could not take cargo off PATH" >&2
  exit 1
fi
"$scratch/venv/bin/python" -m pip install -q --disable-pip-version-check "$wheel"

cd "$scratch"
python=$scratch/venv/bin/python
# The quick start (the README's and python/tests/quickstart.py).
"$python" "$repo/python/tests/quickstart.py" | tee quickstart.txt
grep -q "TRUE error" quickstart.txt
test -f out/python-run/summary.json
# The binary the wheel carries: the console script, python -m, the Ray
# driver's lookup.
servocell --version
"$python" -m servocell run stereo --set task.duration_s=1 --out module-run > /dev/null
test -f module-run/summary.json
bundled=$("$python" -c 'import servocell.distributed as d; print(d._binary(None))')
case "$bundled" in
  "$scratch/venv/"*) ;;
  *) echo "test-wheel.sh: servocell.distributed found $bundled, not the wheel's binary" >&2; exit 1 ;;
esac
status=0
"$python" -m servocell run no-such-scenario --out bad 2> bad.txt || status=$?
if [ "$status" -ne 2 ] || [ -e bad ]; then
  echo "test-wheel.sh: a bad scenario through python -m servocell exited $status (expected 2, nothing written)" >&2
  exit 1
fi
echo "test-wheel.sh: $(basename "$wheel") installs and runs with no Rust toolchain"
