#!/usr/bin/env bash
# One summary of how this build runs on a machine's Vulkan device, in about 10 minutes or less: the
# devices, `flow4d selftest`, the conv benchmarks in both row orders (with the CPU reference beside them),
# `flow4d tune` on a generated AV2-scale log, and end-to-end profiles of that log in both orders and in the
# tuned variants (float32 and float16 storage), in the row-lanes layout and with spread workgroups, with a
# Chrome trace. It needs
# only the repository and a build (scripts/build.sh); nothing is installed or downloaded, so it runs on a
# machine that reaches no registry. Results go to OUT (default: a new temporary directory): the raw logs,
# bench.json, trace.json and summary.txt, which is also printed.
#
#   scripts/gpu-bench.sh [BUILD_DIR] [OUT]
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
out=${2:-$(mktemp -d /tmp/flow4d-gpu-bench.XXXXXX)}
cli=$build/flow4d
bench=$build/bench/flow4d_bench
for f in "$cli" "$bench"; do
  [[ -x $f ]] || { echo "gpu-bench: $f is missing: build first (scripts/build.sh), or name the build directory" >&2; exit 2; }
done
python=$(command -v /usr/bin/python3 || command -v python3 || true)
[[ -n $python ]] || { echo "gpu-bench: needs python3 (the standard library only) for the summary" >&2; exit 2; }
mkdir -p "$out"

step() {  # name, time limit in s, command...: runs it with its output in $out/name.log; never stops the script
  local name=$1 limit=$2
  shift 2
  local t0=$SECONDS rc=0
  timeout "$limit" "$@" >"$out/$name.log" 2>&1 || rc=$?
  echo "$name rc=$rc $((SECONDS - t0))s" >>"$out/steps.txt"
}

: >"$out/steps.txt"
step devices 60 "$cli" devices
step selftest 180 "$cli" selftest
step conv_bench 240 "$bench" --benchmark_filter='BM_Conv(Vulkan|Cpu)/' --benchmark_out="$out/bench.json" --benchmark_out_format=json
step synth 60 "$cli" synth --out "$out/av2.h5" --frames 6 --scale av2 --force
# The conv variants timed on the same log (`flow4d tune`), into a tuning file of this run only; the
# untuned runs read none, whatever this machine's own cache holds.
step tune 300 env FLOW4D_TUNING="$out/tuning.json" "$cli" tune --input "$out/av2.h5" --target 4 --repeats 1
for order in sorted natural tuned fp16 rowlanes guessed exact spread recorded; do
  trace=() precision=fp32 variant= guess= groups= reuse=
  [[ $order == spread ]] && conv_order=sorted groups=spread  # mask-order convs spread their workgroups, as on lavapipe
  [[ $order == guessed ]] && conv_order=sorted guess=1  # every level at a size guessed from the sample before: one wait
  [[ $order == exact ]] && conv_order=sorted guess=0    # a wait for the site counts, then the network at their sizes
  [[ $order == recorded ]] && conv_order=sorted reuse=0  # every sample recorded, no kept command buffer replayed
  [[ $order == rowlanes ]] && conv_order=sorted variant=r8c32w64o  # lavapipe's default layout, on this GPU
  [[ $order == sorted ]] && trace=(--trace "$out/trace.json")
  tuning=$out/none.json
  [[ $order != rowlanes && $order != guessed && $order != exact && $order != spread && $order != recorded ]] && conv_order=$order
  [[ $order == tuned ]] && tuning=$out/tuning.json conv_order=sorted
  [[ $order == fp16 ]] && tuning=$out/tuning.json conv_order=sorted precision=fp16
  step "infer_$order" 120 env FLOW4D_CONV_ORDER=$conv_order FLOW4D_TUNING="$tuning" FLOW4D_CONV_VARIANT=$variant \
    FLOW4D_GUESS_SIZES=$guess FLOW4D_CONV_GROUPS=$groups FLOW4D_REUSE_COMMANDS=$reuse "$cli" infer --input "$out/av2.h5" \
    --untrained --profile --precision $precision --output "$out/flow_$order.h5" --force "${trace[@]}"
done
if cmp -s "$out/flow_sorted.h5" "$out/flow_natural.h5"; then echo "orders_agree yes" >>"$out/steps.txt"; else echo "orders_agree NO" >>"$out/steps.txt"; fi
if cmp -s "$out/flow_sorted.h5" "$out/flow_spread.h5"; then echo "spread_agrees yes" >>"$out/steps.txt"; else echo "spread_agrees NO" >>"$out/steps.txt"; fi
if cmp -s "$out/flow_sorted.h5" "$out/flow_recorded.h5"; then echo "replays_agree yes" >>"$out/steps.txt"; else echo "replays_agree NO" >>"$out/steps.txt"; fi

"$python" - "$out" <<'EOF' | tee "$out/summary.txt"
import json, os, re, sys
out = sys.argv[1]
def read(name):
    p = os.path.join(out, name)
    return open(p, errors="replace").read() if os.path.exists(p) else ""
steps = dict(l.split(" ", 1) for l in read("steps.txt").splitlines() if l.strip())
print("flow4d gpu-bench")
dev = [l for l in read("devices.log").splitlines() if l.strip()]
print("devices:", *(["  " + l for l in dev[:6]] or ["  (none listed)"]), sep="\n")
print("steps:", *["  %-14s %s" % kv for kv in steps.items()], sep="\n")
st = read("selftest.log").strip().splitlines()
print("selftest:", st[-1] if st else "(no output)")
try:
    runs = json.load(open(os.path.join(out, "bench.json")))["benchmarks"]
except Exception:
    runs = []
cases = {}
for b in runs:
    m = re.match(r"BM_Conv(Vulkan|Cpu)/(\d+)/(\d+)/(\d+)/(\d+)(?:/(\d))?", b["name"])
    if not m: continue
    kind, level, cin, cout, k, order = m.groups()
    key = (int(level), int(cin), int(cout), int(k))
    col = "cpu" if kind == "Cpu" else ("sorted" if order == "1" else "natural")
    cases.setdefault(key, {"label": b.get("label", "")})[col] = b.get("GFLOP/s", 0) / 1e9 if b.get("GFLOP/s", 0) > 1e6 else b.get("GFLOP/s", 0)
if cases:
    print("conv GFLOP/s (real pairs; natural / mask-order rows on the device, CPU reference):")
    print("  %-44s %9s %9s %9s" % ("case", "natural", "sorted", "cpu"))
    for key in sorted(cases):
        c = cases[key]
        f = lambda v: "%9.1f" % v if isinstance(v, float) else "%9s" % "-"
        print("  %-44s %s %s %s" % ("%d->%d %s" % (key[1], key[2], c["label"]), f(c.get("natural")), f(c.get("sorted")), f(c.get("cpu"))))
tune = [l for l in read("tune.log").splitlines() if l.startswith(("tune:", "end to end"))]
print("conv variants (flow4d tune):", *(["  " + l for l in tune] or ["  (no result: see tune.log)"]), sep="\n")
for order, what in (("sorted", "rows in mask order (default variants)"), ("natural", "rows in natural order"),
                    ("tuned", "the variants tune chose"), ("fp16", "float16 storage, tuned variants"),
                    ("rowlanes", "every conv in r8c32w64o (the row-lanes layout lavapipe runs by default)"),
                    ("guessed", "sizes guessed from the sample before (one host wait)"),
                    ("exact", "a wait for the site counts, exact sizes"),
                    ("spread", "workgroups of the mask-order convs spread over their rows (lavapipe's rule, for comparison)"),
                    ("recorded", "every sample recorded (FLOW4D_REUSE_COMMANDS=0; the default replays a kept command buffer)")):
    prof = read("infer_%s.log" % order)
    keep = [l for l in prof.splitlines() if re.search(r"profile:|^\s+(warp|voxelize|kernel maps|4D network|head|upload|total|wall|recording|per sample|peak|4D network:|conv variants|\d+ of \d+ sample)", l)]
    print("end to end, generated AV2-scale log, %s:" % what, *(keep or ["  (no profile: see infer_%s.log)" % order]), sep="\n")
print("flow files of both orders identical:", steps.get("orders_agree", "?"))
print("flow files of linear and spread workgroups identical:", steps.get("spread_agrees", "?"))
print("flow files replayed and recorded identical:", steps.get("replays_agree", "?"))
print("logs, bench.json, trace.json in", out)
EOF
