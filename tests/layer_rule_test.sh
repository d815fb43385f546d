#!/usr/bin/env bash
# The layer rule holds on the sources, and it is a rule that can fail: on a copy of the tree, an include
# planted from a lower layer into a higher one, a header in no layer, and a layers table in
# docs/architecture.md that disagrees with the script, and the command reaching past the public API are each
# refused, naming the offence.
set -euo pipefail
src=$1
check="/usr/bin/python3 $src/scripts/check_layers.py"
$check "$src"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fresh_copy() {
  rm -rf "$work/tree"
  mkdir -p "$work/tree"
  cp -r "$src/include" "$src/src" "$src/host_ref" "$src/python" "$src/docs" "$src/scripts" "$src/tests" "$work/tree/"
}
expect_refusal() {  # what, pattern
  if out=$($check "$work/tree" 2>&1); then echo "FAIL: $1 passed the layer check" >&2; exit 1; fi
  grep -q "$2" <<<"$out" || { echo "FAIL: $1 refused without naming it: $out" >&2; exit 1; }
  echo "ok: $1 refused"
}
fresh_copy
echo '#include "model/graph.h"' >> "$work/tree/src/core/sparse.h"
expect_refusal "core including model" "src/core/sparse.h:.*reaches up from src/core to src/model"
fresh_copy
echo '#include "cpu/network.h"' >> "$work/tree/host_ref/kernel_map.cpp"
expect_refusal "host_ref including the CPU executor" "host_ref/kernel_map.cpp:.*reaches up from host_ref to src/cpu"
fresh_copy
echo '#include "tests/gpu_test.h"' >> "$work/tree/src/model/graph.cpp"
expect_refusal "a header in no layer" "names a header in no layer"
fresh_copy
sed -i 's/| `vk` | `src\/vk` |/| `vulkan` | `src\/vk` |/' "$work/tree/docs/architecture.md"
expect_refusal "a renamed layer in the docs" "its layers table is"
fresh_copy
sed -i 's/| `formats` | `src\/formats` | libflow4d_tools |/| `formats` | `src\/formats` | libflow4d |/' "$work/tree/docs/architecture.md"
expect_refusal "a folder in the wrong library" "puts .* in libflow4d"
fresh_copy
touch "$work/tree/include/flow4d/stream.h"
expect_refusal "an unlisted public header" "public-headers list"
fresh_copy
echo '#include "eval/render.h"' >> "$work/tree/src/cli/render_command.cpp"
expect_refusal "the command including an internal header" "src/cli uses the public API only, not src/eval"
