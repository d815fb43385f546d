#!/usr/bin/env bash
# The README's third command: installs what is missing, builds, and installs flow4d-vk under PREFIX
# (default /usr/local): the flow4d command, libflow4d and libflow4d_tools, the public headers, the CMake
# package (PREFIX/lib/cmake/flow4d) and the Python module (PREFIX/lib/python3/dist-packages).
set -euo pipefail
cd "$(dirname "$0")/.."
prefix=${1:-/usr/local}
./scripts/install-deps.sh
./scripts/build.sh
cmake --install build --prefix "$prefix"
echo "install: flow4d-vk in $prefix; use it with find_package(flow4d) (CMAKE_PREFIX_PATH=$prefix)"
echo "install: Python: PYTHONPATH=$prefix/lib/python3/dist-packages /usr/bin/python3 -c 'import flow4d'"
