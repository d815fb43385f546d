#!/usr/bin/env bash
# The README's first command: installs what is missing, builds, lists the Vulkan devices and runs the
# self-test on the one chosen (FLOW4D_DEVICE or --device picks another).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/build.sh
./build/flow4d devices
./build/flow4d "$@" selftest
