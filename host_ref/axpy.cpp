#include "host_ref/axpy.h"

#include "flow4d/error.h"

namespace flow4d::ref {

void axpy(float a, std::span<const float> x, std::span<float> y, float bias) {
  if (x.size() != y.size()) throw Error("axpy: x and y differ in length");
  for (size_t i = 0; i < x.size(); ++i) {
    const float ax = a * x[i];
    const float s = ax + y[i];
    y[i] = s + bias;
  }
}

}  // namespace flow4d::ref
