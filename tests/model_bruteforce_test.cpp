// An independent check of the model's semantics: a tiny configuration evaluated densely, in double
// precision, straight from the checkpoint's tensors (stored layouts, unfolded BatchNorm, the 1x1x1x1
// [in][out] reading), without any of the engine's ops, must match the CPU executor.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "cpu/network.h"

namespace flow4d {
namespace {

using core::RawTensor;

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
};

const RawTensor& W(const core::TensorMap& w, const std::string& k) { return w.at(k); }

// Eval-mode BatchNorm then an activation, at active cells.
void bn_act(Dense& d, const core::TensorMap& w, const std::string& p, double eps, int act /*0 none 1 relu 2 leaky*/) {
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

Dense concat(const std::vector<const Dense*>& parts) {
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

// Submanifold conv with weight [out, kx, ky, kz, kt, in]: out(c) = sum_r W[:, r, :] x(c + r - k/2).
Dense subm(const Dense& x, const RawTensor& w, std::array<int, 4> k) {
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
Dense fuse(const Dense& x, const RawTensor& w) {
  const int cout = int(w.shape[0]), cin = x.c;
  Dense out(x.g, cout);
  out.active = x.active;
  for (int cell = 0; cell < x.g.cells(); ++cell)
    if (x.active[cell])
      for (int co = 0; co < cout; ++co)
        for (int ci = 0; ci < cin; ++ci) out.at(cell)[co] += x.at(cell)[ci] * w.data[size_t(ci) * cout + co];
  return out;
}

Grid4 coarse(const Grid4& g, std::array<int, 4> s) { return {g.x / s[0], g.y / s[1], g.z / s[2], g.t / s[3]}; }

// Pooling, kernel = stride: out(o) = sum_r W[:, r, :] x(o * s + r) where some input is active.
Dense pool(const Dense& x, const RawTensor& w, std::array<int, 4> s) {
  const int cout = int(w.shape[0]), cin = x.c, K = s[0] * s[1] * s[2] * s[3];
  Dense out(coarse(x.g, s), cout);
  for (int i = 0; i < x.g.x; ++i)
    for (int j = 0; j < x.g.y; ++j)
      for (int k = 0; k < x.g.z; ++k)
        for (int l = 0; l < x.g.t; ++l) {
          const int cell = x.g.at(i, j, k, l);
          if (!x.active[cell]) continue;
          const int o = out.g.at(i / s[0], j / s[1], k / s[2], l / s[3]);
          const int r = (((i % s[0]) * s[1] + j % s[1]) * s[2] + k % s[2]) * s[3] + l % s[3];
          out.active[o] = 1;
          for (int co = 0; co < cout; ++co)
            for (int ci = 0; ci < cin; ++ci) out.at(o)[co] += w.data[(size_t(co) * K + r) * cin + ci] * x.at(cell)[ci];
        }
  return out;
}

// Inverse conv onto the fine sites `fine`: out(i) = W[:, r(i), :] x(parent(i)).
Dense inverse(const Dense& x, const RawTensor& w, std::array<int, 4> s, const Dense& fine) {
  const int cout = int(w.shape[0]), cin = x.c, K = s[0] * s[1] * s[2] * s[3];
  Dense out(fine.g, cout);
  out.active = fine.active;
  for (int i = 0; i < fine.g.x; ++i)
    for (int j = 0; j < fine.g.y; ++j)
      for (int k = 0; k < fine.g.z; ++k)
        for (int l = 0; l < fine.g.t; ++l) {
          const int cell = fine.g.at(i, j, k, l);
          if (!fine.active[cell]) continue;
          const int p = x.g.at(i / s[0], j / s[1], k / s[2], l / s[3]);
          const int r = (((i % s[0]) * s[1] + j % s[1]) * s[2] + k % s[2]) * s[3] + l % s[3];
          for (int co = 0; co < cout; ++co)
            for (int ci = 0; ci < cin; ++ci) out.at(cell)[co] += w.data[(size_t(co) * K + r) * cin + ci] * x.at(p)[ci];
        }
  return out;
}

Dense stdb(const core::TensorMap& w, const std::string& name, const Dense& x) {
  const std::string p = "network_4D." + name + ".";
  Dense s1 = subm(x, W(w, p + "spatial_conv_1.weight"), {3, 3, 3, 1});
  bn_act(s1, w, p + "bn_s_1", 1e-5, 2);
  Dense t1 = subm(x, W(w, p + "temporal_conv_1.weight"), {1, 1, 1, 3});
  bn_act(t1, w, p + "bn_t_1", 1e-5, 2);
  Dense f1 = fuse(concat({&s1, &t1, &x}), W(w, p + "fusion_conv_1.weight"));
  bn_act(f1, w, p + "bn_fusion_1", 1e-5, 2);
  Dense s2 = subm(f1, W(w, p + "spatial_conv_2.weight"), {3, 3, 3, 1});
  bn_act(s2, w, p + "bn_s_2", 1e-5, 2);
  Dense t2 = subm(f1, W(w, p + "temporal_conv_2.weight"), {1, 1, 1, 3});
  bn_act(t2, w, p + "bn_t_2", 1e-5, 2);
  Dense y = fuse(concat({&s2, &t2, &f1}), W(w, p + "fusion_conv_2.weight"));
  bn_act(y, w, p + "bn_fusion_2", 1e-5, 2);
  return y;
}

TEST(ModelBruteForceTest, TinyConfigurationMatchesTheCpuExecutor) {
  model::ModelConfig cfg;
  cfg.voxels.min = {0.0f, 0.0f, 0.0f};
  cfg.voxels.max = {3.2f, 3.2f, 1.6f};  // 16 x 16 x 8: one cell left after all four poolings
  cfg.voxels.voxel = 0.2f;
  cfg.voxels.frames = 3;
  const core::TensorMap w = model::random_flow4d_weights(11);
  const model::ModelGraph graph = model::build_flow4d_graph(cfg, w);

  // Three frames of points in (and a little outside) the box; identity poses.
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> ux(-0.2f, 3.4f), uz(-0.1f, 1.7f);
  std::vector<std::vector<float>> pts(3);
  for (auto& f : pts)
    for (int i = 0; i < 400; ++i) f.insert(f.end(), {ux(rng), ux(rng), uz(rng)});
  std::vector<model::LogFrame> frames;
  const std::array<float, 16> I = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  for (auto& f : pts) frames.push_back({f, {}, I});
  const model::ModelInput in = model::prepare_input(frames, cfg);
  const model::ModelOutput out = cpu::run_flow4d_cpu(graph, in);

  // Dense evaluation. Voxel cell: floor(fl32(fl32(p - min) / voxel)) (the definition).
  const Grid4 g0{16, 16, 8, 3};
  auto cell_of = [&](const float* p, int t) {
    int c[3];
    for (int a = 0; a < 3; ++a) {
      const float q = (p[a] - cfg.voxels.min[a]) / cfg.voxels.voxel;
      c[a] = int(std::floor(q));
    }
    return g0.inside(c[0], c[1], c[2], t) ? g0.at(c[0], c[1], c[2], t) : -1;
  };
  std::vector<std::vector<std::pair<int, int>>> members(g0.cells());  // (frame, point) per cell
  for (int t = 0; t < 3; ++t)
    for (int i = 0; i < int(pts[t].size() / 3); ++i)
      if (int c = cell_of(&pts[t][3 * i], t); c >= 0) members[c].push_back({t, i});
  // VFE: features, Linear(9, 16) -> BN(1e-3) -> ReLU per point; voxel = mean.
  const RawTensor& pfn = W(w, "embedder_4D.feature_net.pfn_layers.0.0.weight");
  std::map<std::pair<int, int>, std::array<double, 16>> point_feat;
  Dense x(g0, 16);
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
        f[6 + a] = p - (cell[a] * 0.2 + 0.1 + cfg.voxels.min[a]);
      }
      Dense one(Grid4{1, 1, 1, 1}, 16);
      one.active[0] = 1;
      for (int o = 0; o < 16; ++o)
        for (int k = 0; k < 9; ++k) one.v[o] += pfn.data[o * 9 + k] * f[k];
      bn_act(one, w, "embedder_4D.feature_net.pfn_layers.0.1", 1e-3, 1);
      std::array<double, 16> pf;
      for (int o = 0; o < 16; ++o) pf[o] = one.v[o], x.at(c)[o] += one.v[o] / double(members[c].size());
      point_feat[{t, i}] = pf;
    }
  }
  // The U-Net.
  const std::array<int, 4> s222{2, 2, 2, 1}, s221{2, 2, 1, 1};
  Dense l1a = stdb(w, "STDB_1_1_1", x), l1 = stdb(w, "STDB_1_1_2", l1a);
  Dense l2in = pool(l1, W(w, "network_4D.STDB_1_1_2.pool.weight"), s222);
  Dense l2 = stdb(w, "STDB_2_1_2", stdb(w, "STDB_2_1_1", l2in));
  Dense l3in = pool(l2, W(w, "network_4D.STDB_2_1_2.pool.weight"), s222);
  Dense l3 = stdb(w, "STDB_3_1_2", stdb(w, "STDB_3_1_1", l3in));
  Dense l4in = pool(l3, W(w, "network_4D.STDB_3_1_2.pool.weight"), s222);
  Dense l4 = stdb(w, "STDB_4_1_2", stdb(w, "STDB_4_1_1", l4in));
  Dense l5in = pool(l4, W(w, "network_4D.STDB_4_1_2.pool.weight"), s221);
  Dense l5 = stdb(w, "STDB_5_1_2", stdb(w, "STDB_5_1_1", l5in));
  Dense u4 = inverse(l5, W(w, "network_4D.up_subm_5.weight"), s221, l4);
  Dense d4 = stdb(w, "STDB_4_2_1", concat({&u4, &l4}));
  Dense u3 = inverse(d4, W(w, "network_4D.up_subm_4.weight"), s222, l3);
  Dense d3 = stdb(w, "STDB_3_2_1", concat({&u3, &l3}));
  Dense u2 = inverse(d3, W(w, "network_4D.up_subm_3.weight"), s222, l2);
  Dense d2 = stdb(w, "STDB_2_2_1", concat({&u2, &l2}));
  Dense u1 = inverse(d2, W(w, "network_4D.up_subm_2.weight"), s222, l1);
  Dense d1 = stdb(w, "STDB_1_2_1", concat({&u1, &l1}));
  ASSERT_GT(std::count(l5.active.begin(), l5.active.end(), 1), 0) << "the test wants sites on every level";

  // Head on pc0 (frame 1): [voxel feature, point feature] -> Linear -> BN -> ReLU -> Linear.
  const std::string h = "pointhead_3D.PPmodel_flow.";
  double worst = 0, scale = 0;
  size_t compared = 0;
  for (size_t j = 0; j < in.pc0_kept.size(); ++j) {
    const int i = int(in.pc0_kept[j]);
    const int c = cell_of(&pts[1][3 * i], 1);
    ASSERT_EQ(out.pc0_site[j] >= 0, c >= 0);
    if (c < 0) {
      for (int a = 0; a < 3; ++a) EXPECT_EQ(out.residual[3 * j + a], 0.0f);
      continue;
    }
    double feat[32];
    for (int k = 0; k < 16; ++k) feat[k] = d1.at(c)[k], feat[16 + k] = point_feat[{1, i}][k];
    Dense hidden(Grid4{1, 1, 1, 1}, 32);
    hidden.active[0] = 1;
    for (int o = 0; o < 32; ++o) {
      hidden.v[o] = W(w, h + "0.bias").data[o];
      for (int k = 0; k < 32; ++k) hidden.v[o] += W(w, h + "0.weight").data[o * 32 + k] * feat[k];
    }
    bn_act(hidden, w, h + "1", 1e-5, 1);
    for (int a = 0; a < 3; ++a) {
      double r = W(w, h + "3.bias").data[a];
      for (int k = 0; k < 32; ++k) r += W(w, h + "3.weight").data[a * 32 + k] * hidden.v[k];
      worst = std::max(worst, std::abs(r - double(out.residual[3 * j + a])));
      scale = std::max(scale, std::abs(r));
    }
    ++compared;
  }
  EXPECT_GT(compared, 250u);
  EXPECT_GT(scale, 0.1) << "residuals should not be trivially small";
  EXPECT_LE(worst, 1e-4 * std::max(1.0, scale)) << "largest residual difference, dense double vs CPU executor";
}

}  // namespace
}  // namespace flow4d
