#pragma once
// A conv's weights and activation, as the checkpoint loader builds them and every executor reads them.
#include <cstdint>

#include "core/sparse.h"

namespace flow4d::core {

enum class Activation : uint32_t { None = 0, ReLU = 1, LeakyReLU = 2 };

// (K * Cin) x Cout: rows k*Cin .. k*Cin+Cin-1 are W[k].
struct ConvWeights {
  uint32_t K = 1, cin = 0, cout = 0;
  RowMatrix w;
  ConvWeights() = default;
  ConvWeights(uint32_t k, uint32_t ci, uint32_t co) : K(k), cin(ci), cout(co), w(RowMatrix::Zero(k * ci, co)) {}
};

}  // namespace flow4d::core
