#pragma once
// Helpers for the sparse-engine tests: site generators, host <-> device rows, and error measures.
#include <gtest/gtest.h>

#include <memory>
#include <random>
#include <vector>

#include "cpu/row_gemm.h"
#include "core/sparse.h"
#include "host_ref/sparse_conv.h"
#include "ops/rows.h"
#include "vk/buffer.h"
#include "vk/context.h"

namespace flow4d::test {

// Uniformly random distinct coordinates of `grid`.
std::vector<core::Coord> random_coords(const core::Grid& grid, size_t n, uint32_t seed);
// LiDAR-like: sites on a ground plane, a few vertical walls and boxes, repeated over t with small shifts.
std::vector<core::Coord> surface_coords(const core::Grid& grid, size_t approx_n, uint32_t seed);

core::RowMatrix random_rows(size_t n, size_t c, uint32_t seed, float scale = 1.0f);
core::ConvWeights random_weights(uint32_t K, uint32_t cin, uint32_t cout, uint32_t seed);

using ops::download_rows;
using ops::upload_rows;
template <class T>
std::unique_ptr<vk::Buffer> upload_vector(vk::Context& ctx, const std::vector<T>& v) {
  auto b = std::make_unique<vk::Buffer>(ctx, v.size() * sizeof(T));
  b->upload(v);
  return b;
}

using ref::relative_error;  // max |a - b| / max(1, max |b|); NaN is infinitely wrong
bool bitwise_equal(const core::RowMatrix& a, const core::RowMatrix& b);

// The CPU executor's kernels this processor runs: Eigen's, and AVX2's where it has AVX2 with FMA.
std::vector<cpu::CpuKernels> cpu_kernels_here();

}  // namespace flow4d::test
