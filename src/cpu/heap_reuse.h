#pragma once
// The CPU executor and the training network allocate their rows in pieces above glibc's initial 128 KiB
// mmap threshold; each then comes as fresh pages from the kernel and goes back on free, and the page
// faults cost the 4D network about 15% on the AV2 sample (1,600-1,880 ms against 1,371 with the thresholds
// raised) and a 5-frame training step about 20% on two threads (1.37 against 1.65 steps/s). glibc raises
// them by itself after the first large free, which these paths do not reliably reach, so this raises
// them once per process (32 MiB mmap, 256 MiB trim), unless GLIBC_TUNABLES sets malloc's own.
namespace flow4d::cpu {

void keep_freed_memory_for_reuse();

}  // namespace flow4d::cpu
