#!/usr/bin/env bash
# The README's test command: installs what is missing, builds, and runs the whole suite with the Vulkan
# validation layer on (any validation error or warning fails the test it happened in).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh --with-torch
./scripts/build.sh
export FLOW4D_VALIDATION=1
cd build
ctest --output-on-failure --timeout 900 -j 1 "$@"
