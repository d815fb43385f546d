#include "tests/sparse_util.h"

#include <algorithm>
#include <cstring>
#include <set>

namespace flow4d::test {

std::vector<core::Coord> random_coords(const core::Grid& g, size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::set<uint32_t> keys;
  n = std::min<size_t>(n, g.volume());
  while (keys.size() < n) keys.insert(uint32_t(rng() % g.volume()));
  std::vector<core::Coord> out;
  for (uint32_t k : keys) out.push_back(core::coord_of(k, g));
  std::shuffle(out.begin(), out.end(), rng);
  return out;
}

std::vector<core::Coord> surface_coords(const core::Grid& g, size_t approx_n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::set<uint32_t> keys;
  const size_t per_t = std::max<size_t>(1, approx_n / g.t);
  for (uint32_t t = 0; t < g.t && keys.size() < approx_n; ++t) {
    std::mt19937 frame_rng(seed);  // the same scene every frame, shifted by the ego motion
    const int shift = int(t);
    size_t made = 0;
    for (int attempt = 0; made < per_t && attempt < int(per_t) * 8; ++attempt) {
      const float r = u(frame_rng);
      core::Coord c;
      if (r < 0.6f) {  // ground: z = 1, dense near the sensor
        const float rad = u(frame_rng) * u(frame_rng) * float(g.x) / 2;
        const float ang = u(frame_rng) * 6.2831853f;
        c = {int(g.x / 2 + rad * std::cos(ang)) + shift, int(g.y / 2 + rad * std::sin(ang)), int(std::min(1u, g.z - 1)),
             int(t)};
      } else if (r < 0.85f) {  // walls along x
        c = {int(u(frame_rng) * g.x) + shift, int(g.y / 4 + (u(frame_rng) < 0.5f ? 0 : g.y / 2)),
             int(u(frame_rng) * g.z), int(t)};
      } else {  // boxes (cars)
        const int bx = int(u(frame_rng) * 8), by = int(u(frame_rng) * 8);
        c = {int(g.x / 8 * bx + u(frame_rng) * 4) + shift, int(g.y / 8 * by + u(frame_rng) * 2),
             int(u(frame_rng) * std::min(8u, g.z)), int(t)};
      }
      if (!g.contains(c)) continue;
      keys.insert(core::key_of(c, g));
      ++made;
    }
  }
  (void)rng;
  std::vector<core::Coord> out;
  for (uint32_t k : keys) out.push_back(core::coord_of(k, g));
  return out;
}

core::RowMatrix random_rows(size_t n, size_t c, uint32_t seed, float scale) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-scale, scale);
  core::RowMatrix m(n, c);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = u(rng);
  return m;
}

core::ConvWeights random_weights(uint32_t K, uint32_t cin, uint32_t cout, uint32_t seed) {
  core::ConvWeights w(K, cin, cout);
  // Scaled like a trained layer so outputs stay O(1) whatever the fan-in.
  w.w = random_rows(size_t(K) * cin, cout, seed, 1.7f / std::sqrt(float(K * cin)));
  return w;
}

bool bitwise_equal(const core::RowMatrix& a, const core::RowMatrix& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         (a.size() == 0 || std::memcmp(a.data(), b.data(), size_t(a.size()) * sizeof(float)) == 0);
}

std::vector<cpu::CpuKernels> cpu_kernels_here() {
  if (cpu::avx2_fma_available()) return {cpu::CpuKernels::eigen, cpu::CpuKernels::avx2};
  return {cpu::CpuKernels::eigen};
}

}  // namespace flow4d::test
