#!/usr/bin/env bash
# Installs, from Debian's packages, whatever grainlab needs to build and test and is missing.
# Arguments name further packages to install. Safe to run repeatedly: it asks apt only for the packages that are not installed yet.
set -euo pipefail

packages=(
  build-essential cmake git pkg-config
  libeigen3-dev libtomlplusplus-dev libcli11-dev libfmt-dev nlohmann-json3-dev
  libgtest-dev libbenchmark-dev libomp-dev libpng-dev
  libopenmpi-dev openmpi-bin libnlopt-cxx-dev
)
packages+=("$@")  # further packages a script needs (scripts/fuzz.sh: clang and its runtime)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

echo "grainlab: installing missing packages: ${missing[*]}" >&2
sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then sudo_cmd=(sudo); else
    echo "grainlab: need root (or sudo) to install: ${missing[*]}" >&2; exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
if ! "${sudo_cmd[@]}" apt-get install -y --no-install-recommends "${missing[@]}"; then
  "${sudo_cmd[@]}" apt-get update
  "${sudo_cmd[@]}" apt-get install -y --no-install-recommends "${missing[@]}"
fi
