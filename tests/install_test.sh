#!/usr/bin/env bash
# The installed package as a user sees it: install flow4d into a temporary prefix, check that every public
# header compiles on its own and names no implementation dependency, build examples/predict_window
# against the prefix as a separate CMake project, and check that its flow equals `flow4d infer`'s bitwise.
#   install_test.sh BUILD_DIR SOURCE_DIR CXX
set -euo pipefail
build=$1 src=$2 cxx=$3
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
prefix=$work/prefix

cmake --install "$build" --prefix "$prefix" >/dev/null
test -f "$prefix/lib/cmake/flow4d/flow4dConfig.cmake"
test -f "$prefix/lib/cmake/flow4d/flow4dConfigVersion.cmake"

# Each public header on its own, with nothing but the installed include directory.
n=0
for h in "$prefix"/include/flow4d/*.h; do
  name=flow4d/$(basename "$h")
  if grep -nE '#include *[<"](vulkan|volk|Eigen|hdf5|H5|CLI/|png|nlohmann|host_ref|vk/|ops/|model/)' "$h"; then
    echo "FAIL: $name includes an implementation header" >&2
    exit 1
  fi
  echo "#include <$name>" | "$cxx" -std=c++20 -fsyntax-only -Wall -Werror -I"$prefix/include" -x c++ -
  n=$((n + 1))
done
echo "install_test: $n public headers compile on their own"

cmake -S "$src/examples/predict_window" -B "$work/example" -DCMAKE_PREFIX_PATH="$prefix" >/dev/null
cmake --build "$work/example" >/dev/null
echo "install_test: examples/predict_window built against $prefix"

cli=$prefix/bin/flow4d
"$cli" synth --out "$work/scene.h5" --frames 3 --seed 4 >/dev/null
"$cli" infer --untrained --input "$work/scene.h5" --output "$work/cli.h5" --frames 1:2 2>/dev/null
"$work/example/predict_window" "$work/scene.h5" 1 --output "$work/example.h5"
# The example writes one frame; `flow4d eval` of each against the log must print the same table, and the
# raw flow must match bit for bit (h5dump-free: the flow file's datasets are compared by the flow4d module
# when it is built, else by the eval tables alone).
a=$("$cli" eval --pred "$work/cli.h5" --gt "$work/scene.h5")
b=$("$cli" eval --pred "$work/example.h5" --gt "$work/scene.h5")
if [ "$a" != "$b" ]; then
  echo "FAIL: the example's flow scores differently from flow4d infer's" >&2
  diff <(echo "$a") <(echo "$b") >&2 || true
  exit 1
fi
# The shipped weights are installed, and the installed demo runs them from its own prefix.
cmp "$prefix/share/flow4d/weights/flow4d-2f-synth.safetensors" "$src/tools/weights/flow4d-2f-synth.safetensors"
demo=$("$cli" demo --backend cpu --out-dir "$work/demo" 2>&1)
if ! grep -q "shipped weights $prefix/share/flow4d/weights/" <<<"$demo"; then
  echo "FAIL: the installed demo did not run the installed weights:" >&2
  echo "$demo" >&2
  exit 1
fi
echo "install_test: the installed demo runs the installed weights"
if [ -d "$build/python" ] && ls "$build"/python/flow4d*.so >/dev/null 2>&1; then
  PYTHONPATH=$build/python /usr/bin/python3 - "$work/cli.h5" "$work/example.h5" "$work/scene.h5" <<'PY'
import sys
import numpy as np
import flow4d
ts = flow4d.OpenSceneFlowLog(sys.argv[3]).timestamps[1]
a, b = flow4d.read_flow(sys.argv[1], ts), flow4d.read_flow(sys.argv[2], ts)
assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]), "example flow differs from flow4d infer"
print(f"install_test: example flow equals flow4d infer bitwise ({len(a[0])} points)")
PY
fi
