#pragma once
// CPU twins of the GPU's building blocks: exclusive scan and key-value sort.
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

namespace flow4d::ref {

// out[i] = sum of in[0..i); returns the total. Wraps modulo 2^32 like the GPU.
uint32_t exclusive_scan(std::span<const uint32_t> in, std::span<uint32_t> out);

// Sorts (key, value) pairs ascending by key, stably: equal keys keep their order (callers pass value =
// position, which makes it the order by key, then value).
void sort_pairs(std::vector<std::pair<uint32_t, uint32_t>>& pairs);

// The hash finalizer the GPU hash table uses (MurmurHash3 fmix32).
inline uint32_t hash_key(uint32_t k) {
  k ^= k >> 16;
  k *= 0x85ebca6bu;
  k ^= k >> 13;
  k *= 0xc2b2ae35u;
  k ^= k >> 16;
  return k;
}

}  // namespace flow4d::ref
