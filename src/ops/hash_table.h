#pragma once
// The device hash table from site key to row (shaders/hash_*.comp, common/hash.glsl): open addressing,
// linear probing, power-of-two capacity >= 2N, NO_KEY as the empty sentinel. CPU twin: a std::unordered_map
// (the reference defines what a lookup returns, not how the table is laid out).
#include <cstdint>
#include <memory>

#include "vk/buffer.h"
#include "vk/sequence.h"

namespace flow4d::ops {

struct HashTable {
  uint32_t capacity = 0;  // power of two
  std::unique_ptr<vk::Buffer> keys, rows;
  uint32_t mask() const { return capacity - 1; }
};

uint32_t hash_capacity(uint32_t n);

// Inserts keys[i] -> i for i < n (NO_KEY entries skipped; a duplicate key keeps its smallest row).
HashTable build_hash(vk::Sequence& seq, vk::Buffer& keys, uint32_t n);

// rows[i] = row of queries[i] or -1.
void query_hash(vk::Sequence& seq, const HashTable& table, vk::Buffer& queries, uint32_t n, vk::Buffer& rows);

}  // namespace flow4d::ops
