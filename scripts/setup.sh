#!/usr/bin/env bash
# Installs what servocell needs to build, test and run on a fresh Debian
# machine: the C libraries and fonts the plots use (fontconfig, freetype,
# DejaVu). Installs only what is missing; needs root (or sudo) only then.
set -euo pipefail

packages=(pkg-config libfontconfig1-dev libfreetype-dev fonts-dejavu-core)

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

if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: cargo is not on PATH; install a Rust toolchain (rustup) first" >&2
  exit 1
fi
echo "setup: ready ($(cargo --version))"
