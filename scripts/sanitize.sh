#!/usr/bin/env bash
# The test suite under AddressSanitizer (leaks included) and UndefinedBehaviorSanitizer:
#   scripts/sanitize.sh [CTEST ARGS...]
# Builds an instrumented tree in build-asan/ with clang and runs ctest there with the Vulkan validation
# layer on and poisoned buffers, as scripts/test.sh does. Any sanitizer report fails the test it happened
# in (halt_on_error; a leak fails at exit). The only suppressions are named third-party libraries
# (tests/sanitizers/lsan.supp). Not run here: the tests that load the engine into Python or build the
# installed package against an uninstrumented compiler run, which an ASan runtime cannot be injected into
# without LD_PRELOAD tricks; the main suite runs them.
set -euo pipefail
cd "$(dirname "$0")/.."
flags="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -O1"
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_C_FLAGS="$flags" -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
  -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" \
  -DFLOW4D_BUILD_BENCH=OFF -DFLOW4D_BUILD_PYTHON=OFF -DFLOW4D_KEEP_VULKAN_LIBRARIES=ON >/dev/null
cmake --build build-asan -j "$(nproc)" >/dev/null
export ASAN_OPTIONS=detect_leaks=1:halt_on_error=1:abort_on_error=0:detect_odr_violation=0
export LSAN_OPTIONS=suppressions=$PWD/tests/sanitizers/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1:suppressions=$PWD/tests/sanitizers/ubsan.supp
export FLOW4D_VALIDATION=1 FLOW4D_POISON_BUFFERS=1
cd build-asan
ctest --output-on-failure --timeout 900 -j 1 -E '^(python_module|install_and_example|checkpoint_converter)$' "$@"
