#pragma once
// Bit-for-bit equality of float arrays (NaNs included), defined for empty arrays too (memcmp on a null
// pointer is undefined even for zero bytes).
#include <cstring>
#include <span>

#include "core/tensor.h"

namespace flow4d::test {

inline bool bitwise_equal(std::span<const float> a, std::span<const float> b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0);
}

// Two sets of named tensors: the same names, shapes and bits.
inline bool bitwise_equal(const core::TensorMap& a, const core::TensorMap& b) {
  if (a.size() != b.size()) return false;
  for (const auto& [key, t] : a) {
    auto it = b.find(key);
    if (it == b.end() || it->second.shape != t.shape || !bitwise_equal(t.data, it->second.data)) return false;
  }
  return true;
}

}  // namespace flow4d::test
