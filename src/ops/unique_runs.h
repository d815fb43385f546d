#pragma once
// Runs of equal keys in sorted (key, item) pairs -> unique keys, run starts and each item's run index
// (shaders/unique_*.comp). The canonical-order step shared by voxelization and downsampling.
#include <cstdint>

#include "vk/buffer.h"
#include "vk/sequence.h"

namespace flow4d::ops {

struct UniqueRuns {
  vk::Buffer* keys = nullptr;      // >= n_items uints: the unique valid keys, ascending
  vk::Buffer* starts = nullptr;    // >= n_items + 1 uints: run r covers sorted pairs [starts[r], starts[r+1])
  vk::Buffer* item_run = nullptr;  // n_items ints: run of each item, -1 for NO_KEY items
  vk::BufferRange count;           // 4 bytes: the number of runs
};

// `pairs` starts with n_items sorted pairs (key, item index < n_items); slots after them are not read.
void unique_runs(vk::Sequence& seq, vk::Buffer& pairs, uint32_t n_items, const UniqueRuns& out);

}  // namespace flow4d::ops
