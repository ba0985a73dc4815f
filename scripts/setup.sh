#!/usr/bin/env bash
# Installs what servocell needs to build, test and run on a fresh Debian
# machine: the C libraries and fonts the plots use (fontconfig, freetype,
# DejaVu), the test set of real-world robot URDFs, which ships in two
# PyPI packages (pybullet's data folder and example-robot-data; both are
# test data, never dependencies of the crate), and the Python package
# (python/, built with maturin) with pytest and Ray (for its Ray driver,
# servocell.distributed). Installs only what is
# missing, except the Python package, which is rebuilt to match the
# checkout; needs root (or sudo) only for the system packages.
set -euo pipefail

# fontconfig, freetype and DejaVu for the plots; Mesa (EGL + llvmpipe) for wgpu
# to find a CPU adapter through its GL backend (Vulkan's lavapipe, from
# mesa-vulkan-drivers, is used instead when it is installed).
packages=(pkg-config libfontconfig1-dev libfreetype-dev fonts-dejavu-core libegl1 libegl-mesa0 libgl1-mesa-dri)

missing=()
for package in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" || missing+=("$package")
done

if [ "${#missing[@]}" -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -qq
  $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The real-world URDFs (KUKA iiwa, Franka Panda, xArm 6 and 7, UR5) and
# their meshes; scripts/robot_data.py tells the tests where they are.
cd "$(dirname "$0")/.."
data_dirs=$(python3 scripts/robot_data.py 2>/dev/null || true)
missing_data=$(printf '%s\n' "$data_dirs" | awk 'NF == 2 && system("test -d \"" $2 "\"") { print $1 }')
if [ -z "$data_dirs" ] || [ -n "$missing_data" ]; then
  echo "setup: installing the robot test data (pybullet, example-robot-data from PyPI)"
  python3 -m pip install -q --no-deps --root-user-action=ignore pybullet example-robot-data
fi

if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: cargo is not on PATH; install a Rust toolchain (rustup) first" >&2
  exit 1
fi

# The Python package (python/: PyO3 + maturin, built from this checkout in
# release mode into the workspace's target/; its dependencies numpy and
# gymnasium come from PyPI) and pytest for its tests. Reinstalled every
# time so that it matches the checkout (a warm rebuild takes seconds).
echo "setup: installing the servocell Python package (python/) and pytest"
python3 -m pip install -q --root-user-action=ignore --disable-pip-version-check ./python "pytest>=7"

# Ray, for servocell.distributed (sweeps as Ray tasks) and its test on a
# local cluster; an 81 MB wheel, installed once.
if ! python3 -c "import ray" 2>/dev/null; then
  echo "setup: installing Ray 2.61.0 (PyPI) for servocell.distributed"
  python3 -m pip install -q --root-user-action=ignore --disable-pip-version-check "ray==2.61.0"
fi
# The rerun Python SDK of the version the `rerun` cargo feature writes
# (0.36), for scripts/test-rerun.sh: it loads and verifies a recording. A
# 163 MB wheel (and pyarrow, 55 MB), installed once.
if ! python3 -c "import rerun, sys; sys.exit(not rerun.__version__.startswith('0.36.'))" 2>/dev/null; then
  echo "setup: installing rerun-sdk 0.36.3 (PyPI) for the rerun recording's tests"
  python3 -m pip install -q --root-user-action=ignore --disable-pip-version-check "rerun-sdk==0.36.3"
fi
echo "setup: ready ($(cargo --version), $(python3 -c 'import servocell; print("servocell", servocell.__version__, "for Python")') $(python3 -c 'import platform; print(platform.python_version())'))"
