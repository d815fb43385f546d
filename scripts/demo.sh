#!/usr/bin/env bash
# The README's first command: installs what is missing, builds, lists the Vulkan devices, checks every op
# of the chosen device against the CPU reference (`flow4d selftest`), then runs `flow4d demo`: a generated 5-frame LiDAR scene through Flow4D (untrained weights unless --weights is
# given), with the per-stage profile. Output goes to build/demo/. Extra arguments go to `flow4d demo`.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/build.sh
./build/flow4d devices
./build/flow4d selftest
./build/flow4d demo --out-dir build/demo --force "$@"
