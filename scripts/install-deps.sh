#!/usr/bin/env bash
# Installs the Debian 12 packages flow4d-vk needs to build, test and run.
# Idempotent: when every package is already present it changes nothing and asks no mirror.
set -euo pipefail

packages=(
  cmake g++ make pkg-config
  libvulkan-dev libvulkan-volk-dev mesa-vulkan-drivers vulkan-validationlayers vulkan-tools
  glslang-tools
  libeigen3-dev libgtest-dev libbenchmark-dev
  libhdf5-dev nlohmann-json3-dev libcli11-dev libpng-dev
  python3-numpy
)
# Extra packages only some test paths use (writing real torch checkpoints); install on request.
if [ "${FLOW4D_WITH_TORCH:-0}" = "1" ]; then
  packages+=(python3-torch python3-omegaconf)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

echo "install-deps: missing: ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
    SUDO=sudo
  else
    echo "install-deps: not root and no password-less sudo; install them with:" >&2
    echo "  sudo apt-get install --no-install-recommends ${missing[*]}" >&2
    exit 1
  fi
else
  SUDO=
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install-deps: installed ${#missing[@]} packages"
