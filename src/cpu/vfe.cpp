#include "cpu/vfe.h"

#include <algorithm>

#ifdef __SSE2__
#include <emmintrin.h>
#endif

#include "flow4d/error.h"

namespace flow4d::cpu {

namespace {

constexpr int kOut = 16;

struct Layer {
  float w[9][kOut];
  float bias[kOut];
};

Layer layer_of(const RowMatrix& w, const float* bias) {
  if (w.rows() != 9 || w.cols() != kOut || !bias)
    throw Error("vfe: the fast VFE takes a 9 x 16 linear layer with a bias");
  Layer l;
  for (int k = 0; k < 9; ++k)
    for (int c = 0; c < kOut; ++c) l.w[k][c] = w(k, c);
  std::copy(bias, bias + kOut, l.bias);
  return l;
}

// ReLU(f . W + bias), the sum over the 9 inputs in order.
void linear_relu(const Layer& l, const float f[9], float out[kOut]) {
#ifdef __SSE2__
  // The same operations, four channels at a time: GCC 12 kept the 16 sums of the loops below partly in
  // memory around scalar compares, and this was the VFE's largest cost. A product then a sum, as below
  // (no FMA), and max(0, y), which is std::max(y, 0) for every y (-0 and NaN pass through), so the bits
  // are the loops'.
  __m128 acc[kOut / 4];
  for (int q = 0; q < kOut / 4; ++q) acc[q] = _mm_setzero_ps();
  for (int k = 0; k < 9; ++k) {
    const __m128 x = _mm_set1_ps(f[k]);
    for (int q = 0; q < kOut / 4; ++q) acc[q] = _mm_add_ps(acc[q], _mm_mul_ps(x, _mm_loadu_ps(&l.w[k][4 * q])));
  }
  for (int q = 0; q < kOut / 4; ++q)
    _mm_storeu_ps(out + 4 * q, _mm_max_ps(_mm_setzero_ps(), _mm_add_ps(acc[q], _mm_loadu_ps(&l.bias[4 * q]))));
#else
  float acc[kOut] = {};
  for (int k = 0; k < 9; ++k)
    for (int c = 0; c < kOut; ++c) acc[c] += f[k] * l.w[k][c];
  for (int c = 0; c < kOut; ++c) out[c] = std::max(acc[c] + l.bias[c], 0.0f);
#endif
}

}  // namespace

RowMatrix voxel_features_fast(const Voxelization& v, const VoxelSpec& spec, const RowMatrix& w, const float* bias) {
  const Layer l = layer_of(w, bias);
  const int64_t m = int64_t(v.sites.size());
  RowMatrix out(m, kOut);
  // Nothing in this loop allocates or throws, so it needs no core::ParallelErrors.
#pragma omp parallel for schedule(static, 1024)
  for (int64_t s = 0; s < m; ++s) {
    float sum[kOut] = {}, f[9], row[kOut];
    for (uint32_t j = v.site_start[size_t(s)]; j < v.site_start[size_t(s) + 1]; ++j) {
      vfe_point_features(v, spec, v.order[j], int32_t(s), f);
      linear_relu(l, f, row);
      for (int c = 0; c < kOut; ++c) sum[c] += row[c];
    }
    const float count = float(v.site_points(size_t(s)));
    for (int c = 0; c < kOut; ++c) out(s, c) = sum[c] / count;
  }
  return out;
}

RowMatrix point_features_fast(const Voxelization& v, const VoxelSpec& spec, const RowMatrix& w, const float* bias,
                              size_t first, size_t count) {
  if (first + count > v.point_site.size()) throw Error("vfe: points beyond the voxelization");
  const Layer l = layer_of(w, bias);
  RowMatrix out(Eigen::Index(count), kOut);
  // Nothing in this loop allocates or throws, so it needs no core::ParallelErrors.
#pragma omp parallel for schedule(static, 4096)
  for (int64_t r = 0; r < int64_t(count); ++r) {
    float f[9];
    vfe_point_features(v, spec, first + size_t(r), v.point_site[first + size_t(r)], f);
    linear_relu(l, f, out.row(r).data());
  }
  return out;
}

}  // namespace flow4d::cpu
