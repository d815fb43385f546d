#!/usr/bin/env bash
# The README's test command: installs what is missing, builds, and runs the whole suite with the Vulkan
# validation layer on (any validation error or warning fails the test it happened in) and every new buffer
# filled with NaNs (an op that reads memory it never wrote fails too).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh --with-torch
./scripts/build.sh
export FLOW4D_VALIDATION=1
export FLOW4D_POISON_BUFFERS=1  # new buffers hold NaNs, not zeroes: reading unwritten memory fails a test
cd build
ctest --output-on-failure --timeout 900 -j 1 "$@"
