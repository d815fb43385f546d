#!/usr/bin/env bash
# Fault injection: every command that writes a file, run against a full filesystem (a 64 KiB tmpfs), must
# exit 1 with a message that says so, leave no file under the output's name, keep its input unchanged and
# not crash. Needs root and a mountable tmpfs; otherwise it skips (exit 77) and says why.
#   full_disk_test.sh FLOW4D_CLI
set -uo pipefail
cli=$1
work=$(mktemp -d)
full=$work/full
mkdir "$full"
cleanup() { umount "$full" "$work/ro" 2>/dev/null; rm -rf "$work"; }
trap cleanup EXIT
if [ "$(id -u)" -ne 0 ] || ! mount -t tmpfs -o size=64k tmpfs "$full" 2>/dev/null; then
  echo "full_disk_test: skipped: needs root and permission to mount a tmpfs (this is $(id -un))"
  exit 77
fi
dd if=/dev/zero of="$full/.filler" bs=4k 2>/dev/null  # fills it: even a small JSON file does not fit
"$cli" synth --out "$work/log.h5" --frames 3 --seed 2 >/dev/null
"$cli" infer --untrained --num-frames 2 --backend cpu --input "$work/log.h5" --output "$work/flow.h5" 2>/dev/null
sum=$(md5sum "$work/log.h5" | cut -d' ' -f1)
fails=0
expect_full() {  # NAME FINAL_FILE COMMAND...
  local name=$1 final=$2
  shift 2
  local out rc
  out=$("$@" 2>&1)
  rc=$?
  if [ "$rc" -ne 1 ]; then echo "FAIL $name: exit $rc, want 1: $out"; fails=$((fails + 1)); fi
  if ! grep -q "disk is full" <<<"$out"; then echo "FAIL $name: no clear message: $out"; fails=$((fails + 1)); fi
  if [ -e "$final" ]; then echo "FAIL $name: $final exists"; fails=$((fails + 1)); fi
  if ls "$full" | grep -q .; then echo "FAIL $name: left $(ls "$full")"; fails=$((fails + 1)); rm -f "$full"/*; fi
  echo "ok $name"
}
expect_full "infer" "$full/out.h5" "$cli" infer --untrained --num-frames 2 --backend cpu --input "$work/log.h5" --output "$full/out.h5"
expect_full "infer --trace" "$full/trace.json" "$cli" infer --untrained --num-frames 2 --backend cpu --input "$work/log.h5" \
  --output "$work/flow2.h5" --trace "$full/trace.json"
expect_full "synth" "$full/s.h5" "$cli" synth --out "$full/s.h5" --frames 3 --scale av2
expect_full "eval --json" "$full/m.json" bash -c "'$cli' eval --pred '$work/flow.h5' --gt '$work/log.h5' --json '$full/m.json' >/dev/null"
expect_full "render --png" "$full/b.png" "$cli" render --log "$work/log.h5" --pred "$work/flow.h5" --frame 0 --png "$full/b.png" --pixels 2000
# A read-only output directory is found before any work (the probe creates a file: access(2) says yes to root).
ro=$work/ro
mkdir "$ro" && mount -t tmpfs -o ro,size=64k tmpfs "$ro"
expect_read_only() {  # NAME COMMAND...
  local name=$1 out rc
  shift
  out=$("$@" 2>&1)
  rc=$?
  if [ "$rc" -ne 1 ] || ! grep -q "cannot create a file in.*Read-only file system" <<<"$out"; then
    echo "FAIL $name: exit $rc, want 1 and a read-only message before any work: $out"; fails=$((fails + 1))
  elif grep -q "wrote\|^step\|train: step" <<<"$out"; then
    echo "FAIL $name: it worked before refusing: $out"; fails=$((fails + 1))
  else echo "ok $name (read-only)"; fi
}
expect_read_only "infer" "$cli" infer --untrained --num-frames 2 --backend cpu --input "$work/log.h5" --output "$ro/out.h5"
expect_read_only "train" "$cli" train --train "$work/log.h5" --steps 3 --frames 2 --out "$ro/w.safetensors"
umount "$ro"
[ "$(md5sum "$work/log.h5" | cut -d' ' -f1)" = "$sum" ] || { echo "FAIL: the input changed"; fails=$((fails + 1)); }
[ "$fails" -eq 0 ] && echo "full_disk_test: every command refused a full disk cleanly"
exit "$fails"
