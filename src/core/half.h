#pragma once
// IEEE 754 binary16 from float32, rounded to nearest with ties to even (as numpy's float16 and a C
// compiler's _Float16 do): subnormals kept, overflow to infinity, NaN kept NaN. Argoverse 2 submissions
// store flow as float16; flow4d rounds itself because apache-arrow's JavaScript conversion does not.
#include <cstdint>
#include <cstring>

namespace flow4d::core {

inline uint16_t half_bits(float value) {
  uint32_t f;
  std::memcpy(&f, &value, 4);
  const uint16_t sign = uint16_t((f >> 16) & 0x8000u);
  const uint32_t exponent = (f >> 23) & 0xffu, mantissa = f & 0x7fffffu;
  if (exponent == 0xff) return uint16_t(sign | 0x7c00u | (mantissa ? 0x200u : 0u));  // inf, NaN
  const int e = int(exponent) - 127 + 15;                                            // the half's biased exponent
  if (e >= 31) return uint16_t(sign | 0x7c00u);
  if (e <= 0) {  // a half subnormal (or zero): shift the full significand into place, then round
    if (e < -10) return sign;
    const uint32_t significand = mantissa | 0x800000u;
    const int shift = 14 - e;  // 24-bit significand -> 10-bit subnormal field
    uint32_t half = significand >> shift;
    const uint32_t rest = significand & ((1u << shift) - 1), halfway = 1u << (shift - 1);
    if (rest > halfway || (rest == halfway && (half & 1u))) ++half;
    return uint16_t(sign | half);
  }
  uint32_t half = (uint32_t(e) << 10) | (mantissa >> 13);
  const uint32_t rest = mantissa & 0x1fffu;
  if (rest > 0x1000u || (rest == 0x1000u && (half & 1u))) ++half;  // a carry may reach the exponent: correct
  return uint16_t(sign | half);
}

// The float32 a binary16 stands for (exact: every half is a float).
inline float half_to_float(uint16_t h) {
  const uint32_t sign = uint32_t(h & 0x8000u) << 16, exponent = (h >> 10) & 0x1fu, mantissa = h & 0x3ffu;
  uint32_t f;
  if (exponent == 0x1f) {
    f = sign | 0x7f800000u | (mantissa << 13);  // inf, NaN
  } else if (exponent == 0) {
    if (mantissa == 0) {
      f = sign;
    } else {  // a subnormal half is a normal float: shift the leading 1 into place
      int e = 0;
      uint32_t m = mantissa;
      while (!(m & 0x400u)) m <<= 1, --e;
      f = sign | (uint32_t(127 - 15 + 1 + e) << 23) | ((m & 0x3ffu) << 13);
    }
  } else {
    f = sign | ((exponent + 127 - 15) << 23) | (mantissa << 13);
  }
  float value;
  std::memcpy(&value, &f, 4);
  return value;
}

}  // namespace flow4d::core
