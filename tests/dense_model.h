#pragma once
// The brute-force model tests' own definitions (tests/model_bruteforce_test.cpp, tests/deltaflow_bruteforce_
// test.cpp): every op written out densely, in double precision, straight from the checkpoint's tensors (their
// stored layouts, BatchNorm unfolded, the 1x1 [in][out] reading), with none of the engine's ops, so that an
// agreement with an executor checks the engine's semantics rather than its code against itself.
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "core/tensor.h"
#include "core/voxel_spec.h"

namespace flow4d::test::dense {

using core::RawTensor;
using core::TensorMap;

struct Grid4 {
  int x, y, z, t;
  int cells() const { return x * y * z * t; }
  int at(int i, int j, int k, int l) const { return ((i * y + j) * z + k) * t + l; }
  bool inside(int i, int j, int k, int l) const {
    return i >= 0 && j >= 0 && k >= 0 && l >= 0 && i < x && j < y && k < z && l < t;
  }
};

// A dense feature grid with an activity mask.
struct Dense {
  Grid4 g;
  int c;
  std::vector<double> v;
  std::vector<char> active;
  Dense(Grid4 grid, int channels)
      : g(grid), c(channels), v(size_t(grid.cells()) * channels, 0.0), active(grid.cells(), 0) {}
  double* at(int cell) { return &v[size_t(cell) * c]; }
  const double* at(int cell) const { return &v[size_t(cell) * c]; }
  int sites() const { return int(std::count(active.begin(), active.end(), 1)); }
};

inline const RawTensor& W(const TensorMap& w, const std::string& k) { return w.at(k); }

// Eval-mode BatchNorm then an activation, at active cells.
inline void bn_act(Dense& d, const TensorMap& w, const std::string& p, double eps, int act /*0 none 1 relu 2 leaky*/) {
  const auto &ga = W(w, p + ".weight").data, &be = W(w, p + ".bias").data, &mu = W(w, p + ".running_mean").data,
             &var = W(w, p + ".running_var").data;
  for (int cell = 0; cell < d.g.cells(); ++cell) {
    if (!d.active[cell]) continue;
    for (int ch = 0; ch < d.c; ++ch) {
      double& x = d.at(cell)[ch];
      x = (x - mu[ch]) / std::sqrt(double(var[ch]) + eps) * ga[ch] + be[ch];
      if (act == 1) x = std::max(x, 0.0);
      if (act == 2 && x < 0) x *= 0.01;
    }
  }
}

inline Dense concat(const std::vector<const Dense*>& parts) {
  int c = 0;
  for (auto* p : parts) c += p->c;
  Dense out(parts[0]->g, c);
  out.active = parts[0]->active;
  for (int cell = 0; cell < out.g.cells(); ++cell) {
    int at = 0;
    for (auto* p : parts) {
      for (int ch = 0; ch < p->c; ++ch) out.at(cell)[at + ch] = p->at(cell)[ch];
      at += p->c;
    }
  }
  return out;
}

// Submanifold conv with weight [out, kx, ky, kz, kt, in]: out(c) = sum_r W[:, r, :] x(c + r - k/2). A 3D
// checkpoint's [out, kx, ky, kz, in] is the same buffer with kt = 1.
inline Dense subm(const Dense& x, const RawTensor& w, std::array<int, 4> k) {
  const int cout = int(w.shape[0]), cin = x.c;
  Dense out(x.g, cout);
  out.active = x.active;
  for (int i = 0; i < x.g.x; ++i)
    for (int j = 0; j < x.g.y; ++j)
      for (int kz = 0; kz < x.g.z; ++kz)
        for (int l = 0; l < x.g.t; ++l) {
          const int cell = x.g.at(i, j, kz, l);
          if (!x.active[cell]) continue;
          for (int a = 0; a < k[0]; ++a)
            for (int b = 0; b < k[1]; ++b)
              for (int cc = 0; cc < k[2]; ++cc)
                for (int d = 0; d < k[3]; ++d) {
                  const int ni = i + a - k[0] / 2, nj = j + b - k[1] / 2, nk = kz + cc - k[2] / 2,
                            nl = l + d - k[3] / 2;
                  if (!x.g.inside(ni, nj, nk, nl) || !x.active[x.g.at(ni, nj, nk, nl)]) continue;
                  const int r = ((a * k[1] + b) * k[2] + cc) * k[3] + d, K = k[0] * k[1] * k[2] * k[3];
                  const double* in = x.at(x.g.at(ni, nj, nk, nl));
                  for (int co = 0; co < cout; ++co)
                    for (int ci = 0; ci < cin; ++ci)
                      out.at(cell)[co] += w.data[(size_t(co) * K + r) * cin + ci] * in[ci];
                }
        }
  return out;
}

// Kernel volume 1: spconv multiplies by the stored buffer viewed as [in][out].
inline Dense fuse(const Dense& x, const RawTensor& w) {
  const int cout = int(w.shape[0]), cin = x.c;
  Dense out(x.g, cout);
  out.active = x.active;
  for (int cell = 0; cell < x.g.cells(); ++cell)
    if (x.active[cell])
      for (int co = 0; co < cout; ++co)
        for (int ci = 0; ci < cin; ++ci) out.at(cell)[co] += x.at(cell)[ci] * w.data[size_t(ci) * cout + co];
  return out;
}

// A conv's own bias, at active cells.
inline void add_bias(Dense& d, const RawTensor& b) {
  for (int cell = 0; cell < d.g.cells(); ++cell)
    if (d.active[cell])
      for (int ch = 0; ch < d.c; ++ch) d.at(cell)[ch] += b.data[size_t(ch)];
}

// A conv of kernel = stride without padding: floor(S / s) outputs per axis.
inline Grid4 coarse(const Grid4& g, std::array<int, 4> s) { return {g.x / s[0], g.y / s[1], g.z / s[2], g.t / s[3]}; }

// Pooling, kernel = stride: out(o) = sum_r W[:, r, :] x(o * s + r) where some input is active. An input whose
// parent lies past the coarse grid (the last cell of an odd size) reaches no output.
inline Dense pool(const Dense& x, const RawTensor& w, std::array<int, 4> s) {
  const int cout = int(w.shape[0]), cin = x.c, K = s[0] * s[1] * s[2] * s[3];
  Dense out(coarse(x.g, s), cout);
  for (int i = 0; i < x.g.x; ++i)
    for (int j = 0; j < x.g.y; ++j)
      for (int k = 0; k < x.g.z; ++k)
        for (int l = 0; l < x.g.t; ++l) {
          const int cell = x.g.at(i, j, k, l);
          if (!x.active[cell] || !out.g.inside(i / s[0], j / s[1], k / s[2], l / s[3])) continue;
          const int o = out.g.at(i / s[0], j / s[1], k / s[2], l / s[3]);
          const int r = (((i % s[0]) * s[1] + j % s[1]) * s[2] + k % s[2]) * s[3] + l % s[3];
          out.active[o] = 1;
          for (int co = 0; co < cout; ++co)
            for (int ci = 0; ci < cin; ++ci) out.at(o)[co] += w.data[(size_t(co) * K + r) * cin + ci] * x.at(cell)[ci];
        }
  return out;
}

// Inverse conv onto the fine sites `fine`: out(i) = W[:, r(i), :] x(parent(i)); a site without a parent (past
// the coarse grid) gets 0.
inline Dense inverse(const Dense& x, const RawTensor& w, std::array<int, 4> s, const Dense& fine) {
  const int cout = int(w.shape[0]), cin = x.c, K = s[0] * s[1] * s[2] * s[3];
  Dense out(fine.g, cout);
  out.active = fine.active;
  for (int i = 0; i < fine.g.x; ++i)
    for (int j = 0; j < fine.g.y; ++j)
      for (int k = 0; k < fine.g.z; ++k)
        for (int l = 0; l < fine.g.t; ++l) {
          const int cell = fine.g.at(i, j, k, l);
          if (!fine.active[cell] || !x.g.inside(i / s[0], j / s[1], k / s[2], l / s[3])) continue;
          const int p = x.g.at(i / s[0], j / s[1], k / s[2], l / s[3]);
          const int r = (((i % s[0]) * s[1] + j % s[1]) * s[2] + k % s[2]) * s[3] + l % s[3];
          for (int co = 0; co < cout; ++co)
            for (int ci = 0; ci < cin; ++ci) out.at(cell)[co] += w.data[(size_t(co) * K + r) * cin + ci] * x.at(p)[ci];
        }
  return out;
}

// Voxel cell of frame t's point p: floor(fl32(fl32(p - min) / voxel)) (the definition), or -1 outside g.
inline int cell_of(const core::VoxelSpec& spec, const Grid4& g, const float* p, int t) {
  int c[3];
  for (int a = 0; a < 3; ++a) {
    const float q = (p[a] - spec.min[a]) / spec.voxel;
    c[a] = int(std::floor(q));
  }
  return g.inside(c[0], c[1], c[2], t) ? g.at(c[0], c[1], c[2], t) : -1;
}

// The VFE's result: the voxel features on g (t = frame) and every voxelized point's own 16 features.
struct PointStage {
  Dense voxels;
  std::map<std::pair<int, int>, std::array<double, 16>> point_feat;  // by (frame, point)
};

// The VFE: per point the 9 features (xyz, minus its voxel's mean, minus the voxel centre min + (cell + 1/2)
// voxel), Linear(9, 16) -> BN(1e-3) -> ReLU; a voxel's feature is its points' mean. `voxel` is the size in
// double, the centre's own definition; `prefix` names the feature net (e.g. "embedder_4D.feature_net").
inline PointStage point_stage(const core::VoxelSpec& spec, double voxel, const Grid4& g0,
                              const std::vector<std::vector<float>>& pts, const TensorMap& w,
                              const std::string& prefix) {
  std::vector<std::vector<std::pair<int, int>>> members(g0.cells());  // (frame, point) per cell
  for (int t = 0; t < int(pts.size()); ++t)
    for (int i = 0; i < int(pts[t].size() / 3); ++i)
      if (int c = cell_of(spec, g0, &pts[t][3 * i], t); c >= 0) members[c].push_back({t, i});
  const RawTensor& pfn = W(w, prefix + ".pfn_layers.0.0.weight");
  PointStage out{Dense(g0, 16), {}};
  Dense& x = out.voxels;
  for (int c = 0; c < g0.cells(); ++c) {
    if (members[c].empty()) continue;
    x.active[c] = 1;
    double mean[3] = {0, 0, 0};
    for (auto [t, i] : members[c])
      for (int a = 0; a < 3; ++a) mean[a] += pts[t][3 * i + a] / double(members[c].size());
    const int cx = c / (g0.y * g0.z * g0.t), cy = (c / (g0.z * g0.t)) % g0.y, cz = (c / g0.t) % g0.z;
    const int cell[3] = {cx, cy, cz};
    for (auto [t, i] : members[c]) {
      double f[9];
      for (int a = 0; a < 3; ++a) {
        const double p = pts[t][3 * i + a];
        f[a] = p;
        f[3 + a] = p - mean[a];
        f[6 + a] = p - (cell[a] * voxel + voxel / 2 + spec.min[a]);
      }
      Dense one(Grid4{1, 1, 1, 1}, 16);
      one.active[0] = 1;
      for (int o = 0; o < 16; ++o)
        for (int k = 0; k < 9; ++k) one.v[o] += pfn.data[o * 9 + k] * f[k];
      bn_act(one, w, prefix + ".pfn_layers.0.1", 1e-3, 1);
      std::array<double, 16> pf;
      for (int o = 0; o < 16; ++o) pf[o] = one.v[o], x.at(c)[o] += one.v[o] / double(members[c].size());
      out.point_feat[{t, i}] = pf;
    }
  }
  return out;
}

// The point head: [voxel feature (16), point feature (16)] -> Linear(32, 32) -> BN(1e-5) -> ReLU ->
// Linear(32, 3); `prefix` names it (e.g. "pointhead_3D.PPmodel_flow.").
inline std::array<double, 3> point_head(const TensorMap& w, const std::string& prefix, const double* voxel,
                                        const std::array<double, 16>& point) {
  double feat[32];
  for (int k = 0; k < 16; ++k) feat[k] = voxel[k], feat[16 + k] = point[k];
  Dense hidden(Grid4{1, 1, 1, 1}, 32);
  hidden.active[0] = 1;
  for (int o = 0; o < 32; ++o) {
    hidden.v[o] = W(w, prefix + "0.bias").data[o];
    for (int k = 0; k < 32; ++k) hidden.v[o] += W(w, prefix + "0.weight").data[o * 32 + k] * feat[k];
  }
  bn_act(hidden, w, prefix + "1", 1e-5, 1);
  std::array<double, 3> r;
  for (int a = 0; a < 3; ++a) {
    r[a] = W(w, prefix + "3.bias").data[a];
    for (int k = 0; k < 32; ++k) r[a] += W(w, prefix + "3.weight").data[a * 32 + k] * hidden.v[k];
  }
  return r;
}

}  // namespace flow4d::test::dense
