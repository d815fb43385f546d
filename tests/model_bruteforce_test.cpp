// An independent check of the model's semantics: a tiny configuration evaluated densely, in double
// precision, straight from the checkpoint's tensors (stored layouts, unfolded BatchNorm, the 1x1x1x1
// [in][out] reading), without any of the engine's ops, must match the CPU executor.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "cpu/network.h"
#include "tests/dense_model.h"

namespace flow4d {
namespace {

using namespace test::dense;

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

  // Dense evaluation: the VFE, then the U-Net.
  const Grid4 g0{16, 16, 8, 3};
  const PointStage ps = point_stage(cfg.voxels, 0.2, g0, pts, w, "embedder_4D.feature_net");
  const Dense& x = ps.voxels;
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
    const int c = cell_of(cfg.voxels, g0, &pts[1][3 * i], 1);
    ASSERT_EQ(out.pc0_site[j] >= 0, c >= 0);
    if (c < 0) {
      for (int a = 0; a < 3; ++a) EXPECT_EQ(out.residual[3 * j + a], 0.0f);
      continue;
    }
    const std::array<double, 3> r = point_head(w, h, d1.at(c), ps.point_feat.at({1, i}));
    for (int a = 0; a < 3; ++a) {
      worst = std::max(worst, std::abs(r[a] - double(out.residual[3 * j + a])));
      scale = std::max(scale, std::abs(r[a]));
    }
    ++compared;
  }
  EXPECT_GT(compared, 250u);
  EXPECT_GT(scale, 0.1) << "residuals should not be trivially small";
  EXPECT_LE(worst, 1e-4 * std::max(1.0, scale)) << "largest residual difference, dense double vs CPU executor";
}

}  // namespace
}  // namespace flow4d
