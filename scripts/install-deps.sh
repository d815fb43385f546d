#!/usr/bin/env bash
# Installs the Debian 12 packages flow4d-vk needs to build, test and run.
# Idempotent: when every package is already present it changes nothing and asks no mirror.
#   --with-torch   also try python3-torch and python3-omegaconf, which only the checkpoint-converter test
#                  uses (to write real torch checkpoints); if they cannot be installed that test skips.
set -euo pipefail

packages=(
  cmake g++ make pkg-config
  libvulkan-dev libvulkan-volk-dev mesa-vulkan-drivers vulkan-validationlayers vulkan-tools
  glslang-tools
  libeigen3-dev libgtest-dev libbenchmark-dev
  libhdf5-dev nlohmann-json3-dev libcli11-dev libpng-dev
  python3-numpy python3-dev pybind11-dev python3-pytest parallel clang libclang-rt-14-dev
)
# Node.js and npm run `flow4d submit`'s feather writer (the Apache Arrow JavaScript library). A Node.js
# from elsewhere (NodeSource) counts when its node and npm commands work: Debian's npm would conflict.
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then packages+=(nodejs npm); fi
optional=()
if [ "${1:-}" = "--with-torch" ]; then optional=(python3-torch python3-omegaconf); fi

# The Arrow library, pinned by tools/arrow/package-lock.json, from the npm registry (once).
install_arrow() {
  local dir
  dir="$(cd "$(dirname "$0")/.." && pwd)/tools/arrow"
  if [ -f "$dir/node_modules/apache-arrow/package.json" ]; then return 0; fi
  echo "install-deps: npm ci --prefix $dir (apache-arrow, for flow4d submit)"
  npm ci --prefix "$dir" --no-audit --no-fund --loglevel=error >/dev/null
}

missing_of() {
  local p
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || echo "$p"
  done
}
mapfile -t missing < <(missing_of "${packages[@]}")
mapfile -t missing_optional < <(missing_of "${optional[@]}")

if [ ${#missing[@]} -eq 0 ] && [ ${#missing_optional[@]} -eq 0 ]; then
  echo "install-deps: all packages present"
  install_arrow
  exit 0
fi

SUDO=
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
    SUDO=sudo
  else
    echo "install-deps: not root and no password-less sudo; install them with:" >&2
    echo "  sudo apt-get install --no-install-recommends ${missing[*]} ${missing_optional[*]}" >&2
    [ ${#missing[@]} -eq 0 ] && { install_arrow; exit 0; }  # only optional packages are missing
    exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}"
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
if [ ${#missing_optional[@]} -gt 0 ]; then
  echo "install-deps: installing optional ${missing_optional[*]}"
  $SUDO apt-get install -y -qq --no-install-recommends "${missing_optional[@]}" >/dev/null ||
    echo "install-deps: warning: could not install ${missing_optional[*]}; the checkpoint-converter test will skip" >&2
fi
install_arrow
echo "install-deps: done"
