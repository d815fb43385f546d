#pragma once
// Bit-for-bit equality of float arrays (NaNs included), defined for empty arrays too (memcmp on a null
// pointer is undefined even for zero bytes).
#include <cstring>
#include <span>

namespace flow4d::test {

inline bool bitwise_equal(std::span<const float> a, std::span<const float> b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0);
}

}  // namespace flow4d::test
