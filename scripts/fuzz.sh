#!/usr/bin/env bash
# Fuzzes the readers with libFuzzer under AddressSanitizer (leaks included) and UBSan:
#   scripts/fuzz.sh SECONDS [HARNESS...]    (harnesses: safetensors pcd ply bin trajectory h5 params zip;
#   default all; params: ground segmentation and pose_flow parameters; zip: archive entry names)
# Builds an instrumented tree in build-fuzz/ with clang, writes the seed corpus with the project's own
# writers, runs each harness for SECONDS with a 2 GiB memory and a 512 MiB single-allocation cap, prints
# the executions per harness, and fails on any crash, leak, sanitizer report or allocation above the cap.
# HDF5's own leaks on corrupt files are the only suppression (tests/fuzz/lsan.supp).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:?usage: scripts/fuzz.sh SECONDS [HARNESS...]}
shift
harnesses=("$@")
[ ${#harnesses[@]} -eq 0 ] && harnesses=(safetensors pcd ply bin trajectory h5 params zip)
flags="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -O1"
cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_C_FLAGS="$flags" -DCMAKE_CXX_FLAGS="$flags" -DFLOW4D_FUZZ=ON -DFLOW4D_BUILD_TESTS=OFF \
  -DFLOW4D_BUILD_BENCH=OFF -DFLOW4D_BUILD_PYTHON=OFF >/dev/null
targets=(flow4d_fuzz_seeds)
for h in "${harnesses[@]}"; do targets+=("fuzz_$h"); done
cmake --build build-fuzz -j "$(nproc)" --target "${targets[@]}" >/dev/null
corpus=build-fuzz/corpus
build-fuzz/tests/fuzz/flow4d_fuzz_seeds "$corpus" >/dev/null
export ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=0
export LSAN_OPTIONS=suppressions=$PWD/tests/fuzz/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
failed=0
for h in "${harnesses[@]}"; do
  log=build-fuzz/fuzz_$h.log
  mkdir -p "$corpus/$h.work"
  if build-fuzz/tests/fuzz/fuzz_"$h" "$corpus/$h.work" "$corpus/$h" -max_total_time="$seconds" -rss_limit_mb=2048 \
       -malloc_limit_mb=512 -max_len=8192 -timeout=10 -print_final_stats=1 -artifact_prefix=build-fuzz/crash-"$h"- >"$log" 2>&1; then
    runs=$(grep -m1 'stat::number_of_executed_units' "$log" | awk '{print $2}')
    echo "fuzz: $h: ${runs:-?} executions in ${seconds} s, no finding"
  else
    echo "fuzz: $h: FAILED (see $log):"
    grep -E 'ERROR|SUMMARY|Test unit written' "$log" | head -5
    failed=1
  fi
done
exit $failed
