#pragma once
// CPU twins of the GPU's building blocks: exclusive scan, key-value sort, and filling a buffer's tail.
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

// The entries of a buffer sized for `size` rows past the `count` it holds: v[i] = value for
// count <= i < size, or with `repeat_last`, v[i] = v[count] for count < i < size (start offsets: the rows
// past the count become empty runs). Nothing changes when count >= size.
void fill_tail(std::span<uint32_t> v, uint32_t count, uint32_t size, uint32_t value, bool repeat_last);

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
