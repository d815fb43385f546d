#!/usr/bin/env bash
# A dataset split over processes that never talk to each other: 4 shards run by GNU parallel write the same
# files, byte for byte, as one process; a run killed with SIGKILL in the middle and started again ends with
# the same files too, and leaves no partial output behind under a final name.
#   shard_test.sh FLOW4D_CLI
set -euo pipefail
cli=$1
if ! command -v parallel >/dev/null; then
  echo "GNU parallel is missing (apt-get install parallel; scripts/install-deps.sh installs it)" >&2
  exit 1
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir "$work/data"
for s in 1 2 3 4 5 6 7; do "$cli" synth --out "$work/data/log$s.h5" --frames 3 --seed "$s" >/dev/null; done
run=(--untrained --num-frames 3 --backend cpu --dataset "$work/data")

"$cli" infer "${run[@]}" --out-dir "$work/one" 2>/dev/null | tail -1
parallel --will-cite -j 2 "$cli" infer "${run[@]}" --out-dir "$work/four" --shard {}/4 ::: 0 1 2 3 2>/dev/null | grep '^dataset'
for f in "$work"/one/*.h5; do cmp "$f" "$work/four/$(basename "$f")"; done
test "$(ls "$work/four" | wc -l)" -eq 7
echo "shard_test: 4 shards under GNU parallel wrote the same 7 files as one process"

# Killed mid-run: start, wait for the first finished log, SIGKILL, start again.
"$cli" infer "${run[@]}" --out-dir "$work/killed" 2>/dev/null >/dev/null &
pid=$!
for _ in $(seq 1 600); do
  [ -n "$(ls "$work/killed" 2>/dev/null | grep '_flow4d.h5$' || true)" ] && break
  sleep 0.05
done
kill -9 "$pid" 2>/dev/null || true
wait "$pid" 2>/dev/null || true
before=$(ls "$work/killed" | grep -c '_flow4d.h5$' || true)
"$cli" infer "${run[@]}" --out-dir "$work/killed" 2>/dev/null | tail -1
for f in "$work"/one/*.h5; do cmp "$f" "$work/killed/$(basename "$f")"; done
if ls "$work/killed" | grep -q partial; then echo "FAIL: partial files left: $(ls "$work/killed")" >&2; exit 1; fi
echo "shard_test: killed after $before finished log(s), resumed: the same 7 files"
