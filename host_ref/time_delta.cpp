#include "host_ref/time_delta.h"

#include <cmath>
#include <string>

#include "flow4d/error.h"

namespace flow4d::ref {

std::vector<float> delta_coefficients(uint32_t frames, double decay) {
  if (frames < 2 || frames > 16) throw Error("delta: " + std::to_string(frames) + " frames (2 .. 16)");
  if (!std::isfinite(decay)) throw Error("delta: the decay factor is not finite");
  std::vector<float> c(frames - 1);
  for (uint32_t k = 0; k + 1 < frames; ++k) c[k] = float(std::pow(decay, double(k))) / float(frames - 1);
  return c;
}

TimeDelta time_delta(const SiteSet& sites, const RowMatrix& features, const std::vector<float>& coefficients) {
  const uint32_t T = sites.grid.t;
  if (coefficients.size() + 1 != T)
    throw Error("delta: " + std::to_string(coefficients.size()) + " coefficients for " + std::to_string(T) + " frames");
  if (size_t(features.rows()) != sites.size()) throw Error("delta: one feature row per site");
  TimeDelta out;
  out.sites.grid = {sites.grid.x, sites.grid.y, sites.grid.z, 1};
  std::vector<std::vector<float>> rows;
  const size_t C = size_t(features.cols());
  for (size_t i = 0; i < sites.size();) {
    // The run of sites sharing (x, y, z): their keys differ in t only, which is the fastest axis.
    const uint32_t key3 = sites.keys[i] / T;
    std::vector<const float*> frame_row(T, nullptr);
    for (; i < sites.size() && sites.keys[i] / T == key3; ++i) frame_row[sites.keys[i] % T] = features.row(i).data();
    std::vector<float> d(C, 0.0f);
    for (size_t c = 0; c < C; ++c) {
      const float f1 = frame_row[T - 1] ? frame_row[T - 1][c] : 0.0f;
      float sum = 0.0f;
      for (uint32_t k = 0; k + 1 < T; ++k) {
        const float* fk = frame_row[T - 2 - k];
        const float diff = f1 - (fk ? fk[c] : 0.0f);
        const float term = coefficients[k] * diff;
        sum = sum + term;
      }
      d[c] = sum;
    }
    out.sites.keys.push_back(key3);
    rows.push_back(std::move(d));
  }
  out.features.resize(Eigen::Index(rows.size()), Eigen::Index(C));
  for (size_t r = 0; r < rows.size(); ++r)
    for (size_t c = 0; c < C; ++c) out.features(Eigen::Index(r), Eigen::Index(c)) = rows[r][c];
  return out;
}

}  // namespace flow4d::ref
