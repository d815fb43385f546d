// The block types of the paper's ablation (src/model/graph_blocks.cpp, docs/model.md §3): each one's layout,
// their costs in the order the paper measured them, and each one on the Vulkan executor against the CPU
// executor.
#include <gtest/gtest.h>

#include <cstdio>
#include <map>
#include <string>

#include "flow4d/error.h"
#include "flow4d/model.h"
#include "cpu/network.h"
#include "cpu/network_work.h"
#include "model/vulkan_network.h"
#include "model/weights.h"
#include "tests/gpu_test.h"
#include "tests/tiny_model.h"

namespace flow4d {
namespace {

using Shape = std::vector<int64_t>;

model::ModelConfig config_of(const std::string& block, uint32_t frames) {
  model::ModelConfig c;
  c.block = block;
  c.voxels.frames = frames;
  return c;
}

TEST(BlockVariantsTest, EachTypeHasItsOwnLayout) {
  const auto p = model::flow4d_tensor_shapes("STDB-P"), b = model::flow4d_tensor_shapes("STDB-B");
  const auto d = model::flow4d_tensor_shapes("STDB-D"), c4 = model::flow4d_tensor_shapes("Conv4D");
  const std::string e = "network_4D.";
  // STDB-B: STDB-P's four convs in one chain, no fusion; the last temporal conv gives the block's output.
  EXPECT_EQ(b.count(e + "STDB_1_1_1.fusion_conv_1.weight"), 0u);
  EXPECT_EQ(b.at(e + "STDB_1_1_2.temporal_conv_1.weight"), (Shape{16, 1, 1, 1, 3, 16}));
  EXPECT_EQ(b.at(e + "STDB_1_1_2.temporal_conv_2.weight"), (Shape{32, 1, 1, 1, 3, 16}));
  EXPECT_EQ(b.at(e + "STDB_1_2_1.spatial_conv_1.weight"), (Shape{32, 3, 3, 3, 1, 64}));  // reads [upsampled, skip]
  // STDB-D: the second path starts with a temporal conv on the input; one fusion of both paths and the input.
  EXPECT_EQ(d.at(e + "STDB_1_2_1.temporal_conv_2.weight"), (Shape{32, 1, 1, 1, 3, 64}));
  EXPECT_EQ(d.at(e + "STDB_1_2_1.spatial_conv_2.weight"), (Shape{32, 3, 3, 3, 1, 32}));
  EXPECT_EQ(d.at(e + "STDB_1_2_1.fusion_conv_1.weight"), (Shape{16, 1, 1, 1, 1, 32 + 32 + 64}));
  EXPECT_EQ(d.count(e + "STDB_1_2_1.fusion_conv_2.weight"), 0u);
  // Conv4D: full kernels; a projection only where the input is not one slot of the output's width.
  EXPECT_EQ(c4.at(e + "STDB_1_1_1.conv4d_1.weight"), (Shape{16, 3, 3, 3, 3, 16}));
  EXPECT_EQ(c4.count(e + "STDB_1_1_1.shortcut.weight"), 0u);
  EXPECT_EQ(c4.at(e + "STDB_1_1_2.shortcut.weight"), (Shape{32, 1, 1, 1, 1, 16}));
  EXPECT_EQ(c4.at(e + "STDB_4_2_1.shortcut.weight"), (Shape{64, 1, 1, 1, 1, 128}));
  EXPECT_EQ(c4.at(e + "STDB_4_2_1.bn_shortcut.running_var"), (Shape{64}));
  EXPECT_EQ(c4.count(e + "STDB_5_1_1.shortcut.weight"), 0u);
  // Everything around the blocks is the same in all four.
  for (const auto* s : {&b, &d, &c4})
    for (const std::string& key : {e + "STDB_1_1_2.pool.weight", e + "STDB_4_1_2.pool.weight", e + "up_subm_2.weight",
                                   std::string("embedder_4D.feature_net.pfn_layers.0.0.weight"),
                                   std::string("pointhead_3D.PPmodel_flow.3.bias")})
      EXPECT_EQ(s->at(key), p.at(key)) << key;
  // Each type's own random weights build its graph; another type's are refused, naming a tensor.
  for (const std::string& block : model::block_types()) {
    EXPECT_NO_THROW(model::build_flow4d_graph(config_of(block, 5), model::random_flow4d_weights(1, block))) << block;
    if (block == "STDB-P") continue;
    try {
      model::build_flow4d_graph(config_of(block, 5), model::random_flow4d_weights(1));
      ADD_FAILURE() << block << " accepted STDB-P weights";
    } catch (const Error& err) {
      EXPECT_NE(std::string(err.what()).find("network_4D."), std::string::npos) << err.what();
    }
  }
}

TEST(BlockVariantsTest, AnUnknownTypeIsRefusedNamingTheKnownOnes) {
  for (const std::string bad : {"STDB-X", "", "stdb-p"}) {
    try {
      Model::untrained(5, 1, bad);
      ADD_FAILURE() << "'" << bad << "' accepted";
    } catch (const Error& err) {
      const std::string what = err.what();
      EXPECT_NE(what.find("'" + bad + "'"), std::string::npos) << what;
      EXPECT_NE(what.find("Conv4D"), std::string::npos) << what;
    }
  }
  EXPECT_EQ(Model::untrained(2, 1, "STDB-D").info().block, "STDB-D");
  // Learnable parameters are the block type's own (the released STDB-P has 4,603,059).
  std::map<std::string, uint64_t> params;
  for (const std::string& block : model::block_types()) params[block] = Model::untrained(2, 1, block).info().parameters;
  EXPECT_EQ(params["STDB-P"], 4603059u);
  EXPECT_LT(params["STDB-B"], params["STDB-D"]);
  EXPECT_LT(params["STDB-D"], params["STDB-P"]);
  EXPECT_LT(params["STDB-P"], params["Conv4D"]);
}

// The paper's order of cost (GFLOPs of the 4D network: STDB-B < STDB-D < STDB-P < full 4D convs), counted
// over the real pairs of a generated 5-frame window.
TEST(BlockVariantsTest, CostOrdersAsInThePaper) {
  const test::TinyWindow w = test::tiny_five_frame_window(4);
  std::map<std::string, double> gflop;
  for (const std::string& block : model::block_types()) {
    const model::ModelConfig cfg = config_of(block, 5);
    const model::ModelGraph g = model::untrained_graph(cfg, 2);
    gflop[block] = double(cpu::network_work(g, model::prepare_input(w.window, cfg)).real_flops) * 1e-9;
  }
  std::printf("[ GFLOP ] STDB-B %.3f, STDB-D %.3f, STDB-P %.3f, Conv4D %.3f\n", gflop["STDB-B"], gflop["STDB-D"],
              gflop["STDB-P"], gflop["Conv4D"]);
  EXPECT_GT(gflop["STDB-B"], 0.01);
  EXPECT_LT(gflop["STDB-B"], gflop["STDB-D"]);
  EXPECT_LT(gflop["STDB-D"], gflop["STDB-P"]);
  EXPECT_LT(gflop["STDB-P"], gflop["Conv4D"]);
}

class BlockVariantsGpuTest : public test::GpuTest {};

// Vulkan against the CPU executor for every block type (the residual is the new op: it joins the conv as
// a term through the identity map).
TEST_F(BlockVariantsGpuTest, EachTypeMatchesTheCpuExecutor) {
  const test::TinyModel tiny = test::tiny_two_frame_model();
  for (const std::string& block : model::block_types()) {
    SCOPED_TRACE(block);
    const model::ModelGraph g = model::untrained_graph(config_of(block, 2), 3);
    model::VulkanNetwork gpu(ctx(), g);
    const model::ModelOutput got = gpu.run(tiny.input);
    const model::ModelOutput want = cpu::run_flow4d_cpu(g, tiny.input);
    ASSERT_EQ(got.residual.size(), want.residual.size());
    const Eigen::Index n = Eigen::Index(want.residual.size() / 3);
    const core::RowMatrix a = Eigen::Map<const core::RowMatrix>(got.residual.data(), n, 3);
    const core::RowMatrix w = Eigen::Map<const core::RowMatrix>(want.residual.data(), n, 3);
    EXPECT_LE(ref::relative_error(a, w), 1e-4);
    EXPECT_GT(w.cwiseAbs().maxCoeff(), 1e-3f) << "a residual of zeros would pass trivially";
  }
}

}  // namespace
}  // namespace flow4d
