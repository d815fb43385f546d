#pragma once
// CPU definition of the axpy self-test kernel (shaders/axpy.comp): y[i] = ((a * x[i]) + y[i]) + bias,
// each operation rounded to float32 in that order.
#include <span>

namespace flow4d::ref {

void axpy(float a, std::span<const float> x, std::span<float> y, float bias = 0.0f);

}  // namespace flow4d::ref
