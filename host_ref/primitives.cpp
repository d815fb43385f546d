#include "host_ref/primitives.h"

#include <algorithm>

namespace flow4d::ref {

uint32_t exclusive_scan(std::span<const uint32_t> in, std::span<uint32_t> out) {
  uint32_t sum = 0;
  for (size_t i = 0; i < in.size(); ++i) {
    out[i] = sum;
    sum += in[i];
  }
  return sum;
}

void sort_pairs(std::vector<std::pair<uint32_t, uint32_t>>& pairs) {
  std::stable_sort(pairs.begin(), pairs.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
}

void fill_tail(std::span<uint32_t> v, uint32_t count, uint32_t size, uint32_t value, bool repeat_last) {
  for (uint32_t i = count; i < size && i < v.size(); ++i)
    if (!repeat_last)
      v[i] = value;
    else if (i > count)
      v[i] = v[count];
}

}  // namespace flow4d::ref
