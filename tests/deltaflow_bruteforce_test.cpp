// An independent check of DeltaFlow's semantics (OpenSceneFlow's src/models/deltaflow.py and
// src/models/basic/sparse_encoder.py at 848bf86, spconv 2.3.6), as tests/model_bruteforce_test.cpp checks
// Flow4D's: a tiny configuration evaluated densely, in double precision, straight from the checkpoint's
// tensors (tests/dense_model.h: stored layouts, unfolded BatchNorm, the 1x1 [in][out] reading, conv biases),
// without any of the engine's ops, must match the CPU executor. The engine writes the delta and the head's
// gather as convs of its own (src/model/graph_deltaflow.cpp); here they are the definitions themselves.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "cpu/network.h"
#include "tests/dense_model.h"

namespace flow4d {
namespace {

using namespace test::dense;

constexpr double kEps = 1e-5;  // every BatchNorm of the backbone
constexpr int kNone = 0, kReLU = 1;
const std::array<int, 4> kSubm3{3, 3, 3, 1}, kDown{2, 2, 2, 1};

// 16 x 16 x 20 cells: z halves 20 -> 10 -> 5 -> 2 -> 1, so the third down drops z = 4 and its up leaves those
// sites without a parent; x and y end on one cell. The widths change at stage1.1 and stage2.1 (conv shortcuts)
// and not at stage1.2 or the later stages (identity); every up's first block reads [upsampled, skip], wider
// than its output, so it has a conv shortcut, and up4.1.1 an identity one.
model::ModelConfig tiny_config() {
  model::ModelConfig c;
  c.model = model::kDeltaFlow;
  c.voxels.min = {0.0f, 0.0f, 0.0f};
  c.voxels.max = {3.2f, 3.2f, 4.0f};
  c.voxels.voxel = 0.2f;
  c.voxels.frames = 3;
  c.deltaflow.planes = {16, 8, 12, 8, 8, 8, 8, 8, 12, 16};
  c.deltaflow.num_layer = {2, 1, 1, 1, 1, 1, 1, 2, 1};
  c.deltaflow.decay_factor = 0.4;
  return c;
}

// Three frames in (and a little outside) the box. Most points are shared by all frames, moved a little each
// time, so the frames overlap in many cells (where the delta subtracts) and differ in others.
std::vector<std::vector<float>> random_frames(uint32_t seed, int frames) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> ux(-0.2f, 3.4f), uz(-0.2f, 4.2f), jitter(-0.1f, 0.1f);
  std::vector<float> shared;
  for (int i = 0; i < 200; ++i) shared.insert(shared.end(), {ux(rng), ux(rng), uz(rng)});
  std::vector<std::vector<float>> pts(static_cast<size_t>(frames));
  for (auto& f : pts) {
    for (float v : shared) f.push_back(v + jitter(rng));
    for (int i = 0; i < 150; ++i) f.insert(f.end(), {ux(rng), ux(rng), uz(rng)});
  }
  return pts;
}

// D(v) = sum_k decay^k (f_pc1(v) - f_{T-2-k}(v)) / (T - 1) on the union of the frames' (x, y, z) cells
// (frames.g.t = T, t = T - 1 is pc1), f = 0 where the frame has no voxel.
Dense delta(const Dense& frames, double decay) {
  const Grid4& g = frames.g;
  const int T = g.t;
  Dense d(Grid4{g.x, g.y, g.z, 1}, frames.c);
  auto f = [&](int i, int j, int k, int t, int ch) {
    const int cell = g.at(i, j, k, t);
    return frames.active[cell] ? frames.at(cell)[ch] : 0.0;
  };
  for (int i = 0; i < g.x; ++i)
    for (int j = 0; j < g.y; ++j)
      for (int k = 0; k < g.z; ++k) {
        const int cell = d.g.at(i, j, k, 0);
        for (int t = 0; t < T; ++t) d.active[cell] |= frames.active[g.at(i, j, k, t)];
        if (!d.active[cell]) continue;
        for (int n = 0; n + 1 < T; ++n)
          for (int ch = 0; ch < d.c; ++ch)
            d.at(cell)[ch] += std::pow(decay, n) * (f(i, j, k, T - 1, ch) - f(i, j, k, T - 2 - n, ch)) / (T - 1);
      }
  return d;
}

// OpenSceneFlow's ResidualBlock: ReLU(BN(SubM3(ReLU(BN(SubM3(x))))) + shortcut); the shortcut is x when the
// block keeps the width (inc == outc), else BN(x @ W.view(in, out) + bias).
Dense res_block(const TensorMap& w, const std::string& p, const Dense& x, int out) {
  Dense h = subm(x, W(w, p + ".net.0.weight"), kSubm3);
  bn_act(h, w, p + ".net.1", kEps, kReLU);
  Dense y = subm(h, W(w, p + ".net.3.weight"), kSubm3);
  bn_act(y, w, p + ".net.4", kEps, kNone);
  Dense shortcut = x;
  if (x.c != out) {
    shortcut = fuse(x, W(w, p + ".downsample.0.weight"));
    add_bias(shortcut, W(w, p + ".downsample.0.bias"));
    bn_act(shortcut, w, p + ".downsample.1", kEps, kNone);
  }
  for (int cell = 0; cell < y.g.cells(); ++cell)
    if (y.active[cell])
      for (int ch = 0; ch < out; ++ch) y.at(cell)[ch] = std::max(y.at(cell)[ch] + shortcut.at(cell)[ch], 0.0);
  return y;
}

struct Backbone {
  std::vector<Dense> levels;  // conv_input's output, then each stage's: the skips and the coarsest level
  Dense out;                  // up4's, on the union
};

// The MinkUNet: conv_input, four stages (a stride-2 conv, then residual blocks), four ups (the inverse conv
// onto the matching level's sites, [upsampled, skip], residual blocks).
Backbone minkunet(const TensorMap& w, const model::DeltaFlowOptions& o, const Dense& d) {
  const std::string b = "backbone.";
  const std::vector<uint32_t>& P = o.planes;
  Dense x = subm(d, W(w, b + "conv_input.0.weight"), kSubm3);
  bn_act(x, w, b + "conv_input.1", kEps, kReLU);
  x = subm(x, W(w, b + "conv_input.3.weight"), kSubm3);
  bn_act(x, w, b + "conv_input.4", kEps, kReLU);
  std::vector<Dense> levels = {x};
  for (int s = 1; s <= 4; ++s) {
    const std::string p = b + "stage" + std::to_string(s);
    x = pool(x, W(w, p + ".0.net.0.weight"), kDown);
    bn_act(x, w, p + ".0.net.1", kEps, kReLU);
    for (uint32_t j = 1; j <= o.num_layer[size_t(s - 1)]; ++j)
      x = res_block(w, p + "." + std::to_string(j), x, int(P[size_t(s + 1)]));
    levels.push_back(x);
  }
  for (int u = 1; u <= 4; ++u) {
    const std::string p = b + "up" + std::to_string(u);
    const Dense& skip = levels[size_t(4 - u)];
    Dense up = inverse(x, W(w, p + ".0.net.0.weight"), kDown, skip);
    bn_act(up, w, p + ".0.net.1", kEps, kReLU);  // every fine site, parentless ones included
    x = concat({&up, &skip});
    for (uint32_t j = 0; j < o.num_layer[size_t(u + 3)]; ++j)
      x = res_block(w, p + ".1." + std::to_string(j), x, int(P[size_t(u + 5)]));
  }
  return {levels, x};
}

// What the test claims to cover, or the first thing it does not.
std::string coverage_gap(const TensorMap& w, const Dense& frames, const Dense& d, const Backbone& net) {
  const Dense& z5 = net.levels[2];
  if (z5.g.z != 5) return "the third level is not 5 cells high";
  int parentless = 0;
  for (int i = 0; i < z5.g.x; ++i)
    for (int j = 0; j < z5.g.y; ++j) parentless += z5.active[z5.g.at(i, j, 4, 0)];
  if (parentless == 0) return "no site at z = 4 of the 5-high level (the odd size's parentless sites)";
  if (net.levels[4].sites() == 0) return "no site on the coarsest level";
  if (d.sites() >= frames.sites()) return "the frames' voxels do not overlap";
  int without_pc1 = 0;
  for (int cell = 0; cell < d.g.cells(); ++cell)
    without_pc1 += d.active[cell] && !frames.active[size_t(cell) * frames.g.t + size_t(frames.g.t - 1)];
  if (without_pc1 == 0) return "every union cell has pc1";
  if (!w.count("backbone.stage1.1.downsample.0.weight") || w.count("backbone.stage1.2.downsample.0.weight"))
    return "stage1 lacks a conv shortcut followed by an identity one";
  return "";
}

TEST(DeltaFlowBruteForceTest, TinyConfigurationMatchesTheCpuExecutor) {
  const model::ModelConfig cfg = tiny_config();
  ASSERT_EQ(cfg.voxels.grid(), (core::Grid{16, 16, 20, 3}));
  const core::TensorMap w = model::random_weights(23, cfg);
  const model::ModelGraph graph = model::build_graph(cfg, w);
  const std::vector<std::vector<float>> pts = random_frames(9, 3);
  std::vector<model::LogFrame> frames;
  const std::array<float, 16> I = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  for (auto& f : pts) frames.push_back({f, {}, I});
  const model::ModelInput in = model::prepare_input(frames, cfg);
  const model::ModelOutput out = cpu::run_flow4d_cpu(graph, in);

  // Dense evaluation: the VFE per frame, the delta on the union, the MinkUNet.
  const Grid4 g0{16, 16, 20, 3};
  const PointStage ps = point_stage(cfg.voxels, 0.2, g0, pts, w, "pc2voxel.feature_net");
  const Dense d = delta(ps.voxels, cfg.deltaflow.decay_factor);
  const Backbone net = minkunet(w, cfg.deltaflow, d);
  ASSERT_EQ(coverage_gap(w, ps.voxels, d, net), "");

  // Head on pc0 (frame 1): the output at the point's (x, y, z) cell and the point's own features.
  double worst = 0, scale = 0;
  size_t compared = 0, above_parentless = 0;
  for (size_t j = 0; j < in.pc0_kept.size(); ++j) {
    const int i = int(in.pc0_kept[j]);
    const int c = cell_of(cfg.voxels, g0, &pts[1][3 * i], 1);
    ASSERT_EQ(out.pc0_site[j] >= 0, c >= 0) << "pc0 point " << i;
    if (c < 0) {
      for (int a = 0; a < 3; ++a) EXPECT_EQ(out.residual[3 * j + a], 0.0f);
      continue;
    }
    const int cell3 = c / g0.t;  // the same (x, y, z) on the union's grid (t = 1)
    const std::array<double, 3> r =
        point_head(w, "flowdecoder.PPmodel_flow.", net.out.at(cell3), ps.point_feat.at({1, i}));
    for (int a = 0; a < 3; ++a) {
      worst = std::max(worst, std::abs(r[a] - double(out.residual[3 * j + a])));
      scale = std::max(scale, std::abs(r[a]));
    }
    ++compared;
    above_parentless += (cell3 % g0.z) >= 16;  // union z 16..19 lies over the 5-high level's z = 4
  }
  std::printf("DeltaFlow brute force: %zu pc0 points, worst |dense - cpu| %.3g, largest residual %.3g\n", compared,
              worst, scale);
  EXPECT_GT(compared, 200u);
  EXPECT_GT(above_parentless, 0u) << "some compared points should sit over the parentless sites";
  EXPECT_GT(scale, 0.1) << "residuals should not be trivially small";
  EXPECT_LE(worst, 1e-4 * std::max(1.0, scale)) << "largest residual difference, dense double vs CPU executor";
}

}  // namespace
}  // namespace flow4d
