#pragma once
// A set of cells of a grid as one bit each, for the CPU executor's builders (kernel_map_fast, voxelize_fast):
// cells are marked in any order, then listed in key order, and a marked cell's rank among them is found
// in constant time. The device does the same in shaders/kmap_down_*.comp and shaders/voxel_*.comp.
#include <bit>
#include <cstdint>
#include <vector>

namespace flow4d::ref {

class OccupancyBitmap {
 public:
  explicit OccupancyBitmap(uint64_t cells) : bits_((cells + 63) / 64, 0) {}
  static uint64_t words_for(uint64_t cells) { return (cells + 63) / 64; }

  void mark(uint32_t key) { bits_[key / 64] |= uint64_t(1) << (key % 64); }

  // The marked cells in ascending order; afterwards rank() works.
  std::vector<uint32_t> ranked_keys() {
    std::vector<uint32_t> keys;
    first_.resize(bits_.size());
    for (uint64_t w = 0; w < bits_.size(); ++w) {
      first_[w] = uint32_t(keys.size());
      for (uint64_t b = bits_[w]; b; b &= b - 1) keys.push_back(uint32_t(w * 64 + uint64_t(std::countr_zero(b))));
    }
    return keys;
  }
  // The position of a marked cell in ranked_keys().
  int32_t rank(uint32_t key) const {
    const uint64_t below = bits_[key / 64] & ((uint64_t(1) << (key % 64)) - 1);
    return int32_t(first_[key / 64] + uint32_t(std::popcount(below)));
  }

 private:
  std::vector<uint64_t> bits_;
  std::vector<uint32_t> first_;  // marked cells before word w
};

}  // namespace flow4d::ref
