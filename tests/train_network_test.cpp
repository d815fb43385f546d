// The trainable Flow4D (train/network.h) against the inference definitions and against central
// finite differences: eval mode equals the CPU executor on the folded graph of its own export, the load /
// export round trip is bitwise, the whole network's backward matches finite differences in double, and a
// training forward is finite and differs from eval mode.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>

#include "flow4d/error.h"
#include "cpu/network.h"
#include "host_ref/sparse_conv.h"
#include "train/grad_ops.h"
#include "train/network.h"
#include "train/network_conv.h"
#include "host_ref/kernel_map.h"
#include "model/weights.h"
#include "synth/lidar_scene.h"
#include "tests/bitwise.h"
#include "tests/network_gradient_check.h"
#include "tests/tiny_model.h"

namespace flow4d {
namespace {

namespace tr = train;
using Index = Eigen::Index;
using Rd = tr::Rows<double>;

// The CPU executor folds BatchNorm into the weights and sums in another order (and contracts to FMA).
constexpr double kEvalTolerance = 1e-4;

template <class T>
tr::Rows<T> random_rows(Index rows, Index cols, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  tr::Rows<T> m(rows, cols);
  for (Index i = 0; i < m.size(); ++i) m.data()[i] = T(u(rng));
  return m;
}

core::RowMatrix as_rows(const std::vector<float>& v, Index cols) {
  return Eigen::Map<const core::RowMatrix>(v.data(), Index(v.size()) / cols, cols);
}

using test::bitwise_equal;

TEST(TrainNetworkParams, ExportOfLoadIsBitwiseTheWeights) {
  const core::TensorMap w = model::random_flow4d_weights(3);
  model::ModelConfig cfg;
  cfg.voxels.frames = 2;
  EXPECT_TRUE(bitwise_equal(tr::TrainableFlow4D<float>(cfg, w).export_weights(), w));
  EXPECT_TRUE(bitwise_equal(tr::TrainableFlow4D<double>(cfg, w).export_weights(), w));
}

TEST(TrainNetworkParams, LayoutsFollowTheGraphBuilder) {
  const core::TensorMap w = model::random_flow4d_weights(4);
  const model::ModelConfig cfg;
  tr::TrainableFlow4D<float> net(cfg, w);
  const model::ModelGraph& g = net.graph();
  // The 1x1x1x1 quirk: the stored [out,1,1,1,1,in] buffer is read as row-major [in][out].
  const std::string f1 = "network_4D.STDB_1_1_1.fusion_conv_1";
  size_t step = 0;
  while (g.steps[step].name != f1) ++step;
  const tr::Rows<float>& wf = net.params().convs[step].w;
  const std::vector<float>& raw = w.at(f1 + ".weight").data;
  ASSERT_EQ(wf.rows(), 48);
  EXPECT_EQ(wf(5, 7), raw[5 * 16 + 7]);
  // A spatial conv: [out, 3, 3, 3, 1, in] into (27 * in) x out.
  const std::vector<float>& s1 = w.at("network_4D.STDB_1_1_1.spatial_conv_1.weight").data;
  EXPECT_EQ(net.params().convs[0].w(13 * 16 + 2, 9), s1[(9 * 27 + 13) * 16 + 2]);
  EXPECT_EQ(net.params().head.w2(30, 1), w.at("pointhead_3D.PPmodel_flow.3.weight").data[1 * 32 + 30]);
  EXPECT_EQ(net.params().convs[0].bn.running_var(3), w.at("network_4D.STDB_1_1_1.bn_s_1.running_var").data[3]);
  EXPECT_EQ(net.parameter(f1 + ".weight", 5 * 16 + 7), wf(5, 7));
  // parameters() holds the learnable tensors only; set_parameters writes them back.
  tr::ParamMap<float> p = net.parameters();
  EXPECT_EQ(p.count("network_4D.STDB_1_1_1.bn_s_1.running_mean"), 0u);
  size_t running = 0;
  for (const auto& [key, t] : w) running += key.find(".running_") != std::string::npos;
  EXPECT_EQ(p.size(), w.size() - running);
  p.at(f1 + ".weight").data[5 * 16 + 7] = 42.0f;
  net.set_parameters(p);
  EXPECT_EQ(wf(5, 7), 42.0f);
}

// The conv over a concatenation, without forming it, equals grad_ops' definition on the concatenation: a
// small case (one thread) and one above the work threshold where offsets or row blocks go to threads.
void expect_conv_of_concatenation(const core::Grid& grid, int coords, const core::KernelShape& kernel, Index ca,
                                  Index cb, Index cout, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<core::Coord> c;
  for (int i = 0; i < coords; ++i)
    c.push_back({int32_t(rng() % grid.x), int32_t(rng() % grid.y), int32_t(rng() % grid.z), int32_t(rng() % grid.t)});
  const core::SiteSet s = core::site_set_from_coords(c, grid);
  const core::KernelMap sub = ref::submanifold_map(s, kernel);
  const Index n = Index(s.size());
  const Rd a = random_rows<double>(n, ca, seed + 1), b = random_rows<double>(n, cb, seed + 2);
  const Rd w = random_rows<double>(sub.K * (ca + cb), cout, seed + 3), dy = random_rows<double>(n, cout, seed + 4);
  const Rd cat = tr::concat_cols<double>({&a, &b});
  for (const core::KernelMap* map : {&sub, static_cast<const core::KernelMap*>(nullptr)}) {
    SCOPED_TRACE(map ? "mapped" : "identity");
    const Rd wm = map ? w : Rd(w.topRows(ca + cb));
    const Rd y = tr::conv_multi_forward<double>({&a, &b}, map, wm);
    EXPECT_LT((y - tr::conv_forward(cat, map, wm)).cwiseAbs().maxCoeff(), 1e-11);
    const tr::ConvMultiGrad<double> g = tr::conv_multi_backward<double>({&a, &b}, map, wm, dy);
    const tr::ConvGrad<double> want = tr::conv_backward(cat, map, wm, dy);
    EXPECT_LT((g.dw - want.dw).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((g.dx[0] - want.dx.leftCols(ca)).cwiseAbs().maxCoeff(), 1e-11);
    EXPECT_LT((g.dx[1] - want.dx.rightCols(cb)).cwiseAbs().maxCoeff(), 1e-11);
  }
}

TEST(TrainNetworkConv, MultiInputEqualsConvOfConcatenation) {
  expect_conv_of_concatenation({6, 6, 4, 3}, 120, {{3, 3, 3, 1}}, 3, 2, 4, 5);
  expect_conv_of_concatenation({24, 24, 8, 3}, 4000, {{1, 1, 1, 3}}, 64, 64, 96, 6);  // > 2e7 multiply-adds
}

TEST(TrainNetworkForward, EvalModeEqualsCpuExecutor) {
  const test::TinyModel tiny = test::tiny_two_frame_model();
  model::ModelConfig cfg;
  cfg.voxels.frames = 2;
  tr::TrainableFlow4D<float> net(cfg, model::random_flow4d_weights(6));  // tiny_model's weights
  tr::Flow4DCache<float> cache;
  const tr::Rows<float> r = net.forward(tiny.input, cache, tr::Mode::Eval);
  const model::ModelOutput want = cpu::run_flow4d_cpu(model::build_flow4d_graph(cfg, net.export_weights()), tiny.input);
  ASSERT_EQ(r.rows(), Index(tiny.input.pc0_model_points()));
  EXPECT_LE(ref::relative_error(r, as_rows(want.residual, 3)), kEvalTolerance);
  EXPECT_GT(r.cwiseAbs().maxCoeff(), 1e-3f) << "a residual of zeros would pass trivially";
}

TEST(TrainNetworkForward, TrainingModeIsFiniteAndDiffersFromEval) {
  const test::TinyModel tiny = test::tiny_two_frame_model();
  model::ModelConfig cfg;
  cfg.voxels.frames = 2;
  tr::TrainableFlow4D<float> net(cfg, model::random_flow4d_weights(6));
  tr::Flow4DCache<float> train, eval;
  const tr::Rows<float> rt = net.forward(tiny.input, train, tr::Mode::Train);
  const tr::Rows<float> re = net.forward(tiny.input, eval, tr::Mode::Eval);
  EXPECT_TRUE(rt.allFinite());
  EXPECT_GT(ref::relative_error(rt, re), 1e-2);
  // Running statistics: PyTorch's momentum 0.1 with the unbiased batch variance.
  const tr::BatchNorm<float> before = net.params().convs[0].bn;
  net.update_running_stats(train);
  const tr::BatchNormCache<float>& b = train.bn[0];
  const float unbias = float(double(b.n) / double(b.n - 1));
  EXPECT_NEAR(net.params().convs[0].bn.running_mean(2), 0.9f * before.running_mean(2) + 0.1f * b.mean(2), 1e-6);
  EXPECT_NEAR(net.params().convs[0].bn.running_var(2), 0.9f * before.running_var(2) + 0.1f * unbias * b.var(2), 1e-6);
  EXPECT_THROW(net.backward(eval, re), Error);
}

}  // namespace
}  // namespace flow4d

namespace flow4d {
namespace {

// A few hundred points: tiny_model's scene cut to a 12.8 m box around the sensor (64 x 64 x 32 voxels, so
// every level keeps several sites), for the double-precision gradient check.
struct SmallCase {
  model::ModelConfig config;
  model::ModelInput input;
};
SmallCase small_case() {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = 3;
  const auto frames = synth::make_scene(o);
  SmallCase c;
  c.config.voxels.frames = 2;
  c.config.voxels.min = {-6.4f, -6.4f, -3.2f};
  c.config.voxels.max = {6.4f, 6.4f, 3.2f};
  const std::vector<model::LogFrame> window = {{frames[0].lidar, frames[0].ground_mask, frames[0].pose},
                                               {frames[1].lidar, frames[1].ground_mask, frames[1].pose}};
  c.input = model::prepare_input(window, c.config);
  return c;
}

// One entry or two from each kind of parameter; indices are drawn at random within the tensor.
const char* const kCheckedTensors[] = {
    "embedder_4D.feature_net.pfn_layers.0.0.weight",  // VFE linear
    "embedder_4D.feature_net.pfn_layers.0.1.weight",  // VFE BatchNorm gamma
    "network_4D.STDB_1_1_1.spatial_conv_1.weight",    // spatial, first block
    "network_4D.STDB_1_1_1.bn_s_1.weight",            // a BatchNorm gamma
    "network_4D.STDB_2_1_1.temporal_conv_1.weight",   // temporal
    "network_4D.STDB_3_1_1.fusion_conv_1.weight",     // fusion (1x1 quirk), reads x too
    "network_4D.STDB_1_1_2.pool.weight",              // pooling (2,2,2,1)
    "network_4D.STDB_4_1_2.pool.weight",              // pooling (2,2,1,1)
    "network_4D.STDB_5_1_2.spatial_conv_2.weight",    // coarsest level
    "network_4D.up_subm_5.weight",                    // inverse convs
    "network_4D.up_subm_2.weight",
    "network_4D.STDB_1_2_1.spatial_conv_1.weight",  // decoder: reads [upsampled, skip]
    "network_4D.STDB_2_2_1.bn_fusion_2.bias",       // a BatchNorm beta
    "network_4D.STDB_1_2_1.fusion_conv_2.weight",   // the network's last conv
    "pointhead_3D.PPmodel_flow.0.weight",           // head
    "pointhead_3D.PPmodel_flow.1.weight",
    "pointhead_3D.PPmodel_flow.3.weight",
    "pointhead_3D.PPmodel_flow.3.bias",
};

// The analytic gradient of a small network of `block` against central differences, one entry of each of
// `keys` (drawn at random within the tensor).
void expect_gradients_match_finite_differences(const std::string& block, uint32_t seed,
                                               const std::vector<std::string>& keys) {
  SmallCase c = small_case();
  c.config.block = block;
  tr::TrainableFlow4D<double> net(c.config, model::random_flow4d_weights(seed, block));
  const tr::SampleGeometry geometry = tr::prepare_sample(net.graph(), c.input);
  ASSERT_GT(geometry.head_rows.size(), 50u);
  for (uint32_t n : geometry.level_sites) ASSERT_GE(n, 2u) << "every level needs a batch for its BatchNorms";
  std::printf("[ small case ] %zu points, level sites %u %u %u %u %u, %zu head points\n",
              geometry.voxels.point_site.size(), geometry.level_sites[0], geometry.level_sites[1],
              geometry.level_sites[2], geometry.level_sites[3], geometry.level_sites[4], geometry.head_rows.size());
  test::expect_network_gradients(net, geometry, seed, keys);
}

TEST(TrainNetworkBackward, WholeNetworkMatchesFiniteDifferences) {
  expect_gradients_match_finite_differences("STDB-P", 11, {std::begin(kCheckedTensors), std::end(kCheckedTensors)});
}

// The other block types: chains (STDB-B), two paths joined by a fusion (STDB-D), and full 4D convs with a
// shortcut, identity or projected (Conv4D): the residual's gradient reaches the block input twice.
TEST(TrainNetworkBackward, BlockVariantsMatchFiniteDifferences) {
  const std::string e = "network_4D.", d = "network_4D.STDB_1_2_1.";
  expect_gradients_match_finite_differences(
      "STDB-B", 21,
      {e + "STDB_1_1_1.spatial_conv_1.weight", e + "STDB_2_1_1.temporal_conv_1.weight",
       e + "STDB_1_1_2.temporal_conv_2.weight", d + "spatial_conv_1.weight", d + "bn_t_2.weight",
       "pointhead_3D.PPmodel_flow.0.weight"});
  expect_gradients_match_finite_differences(
      "STDB-D", 31,
      {e + "STDB_1_1_1.temporal_conv_2.weight", e + "STDB_1_1_1.spatial_conv_2.weight",
       e + "STDB_2_1_2.fusion_conv_1.weight", d + "temporal_conv_2.weight", d + "bn_fusion_1.bias",
       e + "STDB_1_1_2.pool.weight"});
  expect_gradients_match_finite_differences(
      "Conv4D", 41,
      {e + "STDB_1_1_1.conv4d_1.weight", e + "STDB_1_1_1.conv4d_2.weight", e + "STDB_1_1_2.shortcut.weight",
       e + "STDB_1_1_2.bn_shortcut.weight", e + "STDB_3_1_1.bn_4d_2.bias", d + "conv4d_1.weight", d + "shortcut.weight",
       "embedder_4D.feature_net.pfn_layers.0.0.weight"});
}

TEST(TrainNetworkParams, EveryBlockTypeExportsItsWeightsBitwise) {
  for (const std::string& block : model::block_types()) {
    SCOPED_TRACE(block);
    model::ModelConfig cfg;
    cfg.voxels.frames = 2;
    cfg.block = block;
    const core::TensorMap w = model::random_flow4d_weights(5, block);
    EXPECT_TRUE(bitwise_equal(tr::TrainableFlow4D<float>(cfg, w).export_weights(), w));
  }
}

}  // namespace
}  // namespace flow4d
