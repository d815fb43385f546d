// DeltaFlow's delta (host_ref/time_delta.h): the definition against the formula written out by hand, and
// the way both executors compute it (the DeltaFlow graph's delta step, a pooling conv over the frames)
// against the definition, from no site to 200 k sites.
#include <gtest/gtest.h>

#include "flow4d/error.h"
#include "host_ref/time_delta.h"
#include "host_ref/kernel_map.h"
#include "host_ref/sparse_conv.h"
#include "model/graph.h"
#include "ops/rows.h"
#include "ops/sparse_conv.h"
#include "sparse/site_set.h"
#include "tests/error_of.h"
#include "tests/gpu_test.h"
#include "tests/sparse_util.h"

namespace flow4d {
namespace {

using core::Coord;
using core::Grid;

TEST(TimeDeltaTest, TheDefinitionIsTheFormula) {
  // Five frames (t = 0 oldest .. 4 = pc1), decay 0.4: c_k = 0.4^k / 4 = 0.25, 0.1, 0.04, 0.016.
  const std::vector<float> c = ref::delta_coefficients(5, 0.4);
  ASSERT_EQ(c.size(), 4u);
  EXPECT_EQ(c[0], 0.25f);
  EXPECT_EQ(c[3], float(0.4 * 0.4 * 0.4) / 4.0f);
  const Grid g{4, 4, 2, 5};
  // Site a: pc1 and pc0 (t 4, 3); site b: pc1 only; site c: the oldest frame only (t 0).
  const core::SiteSet s = core::site_set_from_coords({{1, 2, 0, 4}, {1, 2, 0, 3}, {3, 0, 1, 4}, {0, 0, 0, 0}}, g);
  core::RowMatrix f(4, 1);
  for (size_t i = 0; i < s.size(); ++i) {
    const Coord q = s.coord(i);
    f(Eigen::Index(i), 0) = q.x == 1 ? (q.t == 4 ? 2.0f : 0.5f) : q.x == 3 ? 1.0f : 8.0f;
  }
  const ref::TimeDelta d = ref::time_delta(s, f, c);
  ASSERT_EQ(d.sites.size(), 3u);
  EXPECT_EQ(d.sites.grid, (Grid{4, 4, 2, 1}));
  // In canonical order: (0,0,0) the oldest frame only, (1,2,0) pc1 and pc0, (3,0,1) pc1 only.
  EXPECT_EQ(d.sites.coord(0), (Coord{0, 0, 0, 0}));
  EXPECT_EQ(d.features(0, 0), -(0.016f * 8.0f));                                               // -c_3 f_oldest
  EXPECT_EQ(d.features(1, 0), ((0.25f * 1.5f + 0.1f * 2.0f) + 0.04f * 2.0f) + 0.016f * 2.0f);  // pc0 differs
  EXPECT_EQ(d.features(2, 0), ((0.25f * 1.0f + 0.1f * 1.0f) + 0.04f * 1.0f) + 0.016f * 1.0f);  // pc1 alone
  EXPECT_NE(test::error_of([&] { ref::time_delta(s, f, ref::delta_coefficients(3, 0.4)); }).find("coefficients"),
            std::string::npos);
  EXPECT_NE(test::error_of([] { ref::delta_coefficients(1, 0.4); }).find("frames"), std::string::npos);
}

// The delta step of a DeltaFlow graph: its fixed weights over the pooling map across the frames.
const model::ConvStep& delta_step(const model::ModelGraph& g) {
  for (const model::ConvStep& s : g.steps)
    if (s.name == "delta") return s;
  throw Error("no delta step");
}

model::ModelGraph deltaflow_graph(uint32_t frames) {
  model::ModelConfig c;
  c.model = model::kDeltaFlow;
  c.voxels.frames = frames;
  c.deltaflow.planes = {16, 4, 4, 4, 4, 4, 4, 4, 4, 16};  // only the delta step is used
  c.deltaflow.num_layer = {1, 1, 1, 1, 1, 1, 1, 1, 1};
  return model::build_graph(c, model::random_weights(1, c));
}

class TimeDeltaGpuTest : public test::GpuTest {};

// Both executors run the delta as that pooling conv: the CPU's (ref::sparse_conv) and the device's
// (ops::sparse_conv) against the definition, from no site to 200 k. Tolerance 1e-6 relative: the conv
// weighs each frame and sums (pc1 with sum(c_k)), the definition subtracts first, a few float32 roundings apart.
TEST_F(TimeDeltaGpuTest, TheGraphsDeltaStepIsTheDefinitionOnBothExecutors) {
  for (const uint32_t frames : {2u, 5u}) {
    const model::ModelGraph graph = deltaflow_graph(frames);
    const model::ConvStep& step = delta_step(graph);
    ASSERT_TRUE(step.fixed);
    ASSERT_EQ(step.kernel.k, (std::array<int32_t, 4>{1, 1, 1, int32_t(frames)}));
    auto w = ops::upload_rows(ctx(), step.weights[0].w);
    for (const size_t n : {size_t(0), size_t(1), size_t(7), size_t(1000), size_t(200000)}) {
      const Grid g{96, 96, 12, frames};  // small enough that frames share (x, y, z) sites
      const core::SiteSet s = core::site_set_from_coords(test::random_coords(g, n, uint32_t(n + frames)), g);
      const core::RowMatrix f = test::random_rows(s.size(), 16, uint32_t(n) + 16);
      const ref::TimeDelta want = ref::time_delta(s, f, ref::delta_coefficients(frames, 0.4));
      const ref::Downsample d = ref::downsample(s, step.kernel);
      ASSERT_EQ(d.out.keys, want.sites.keys) << "the pooling's sites are the union, in its order";
      const ref::ConvTerm term{&f, &d.map, &step.weights[0]};
      const core::RowMatrix cpu = ref::sparse_conv({&term, 1}, {});
      if (n) {
        EXPECT_LE(test::relative_error(cpu, want.features), 1e-6) << frames << " frames, " << n << " sites";
      }

      auto keys =
          std::shared_ptr<vk::Buffer>(test::upload_vector(ctx(), s.keys.empty() ? std::vector<uint32_t>{0} : s.keys));
      sparse::SiteSet sites(g, uint32_t(s.size()), keys);
      auto x = s.size() ? ops::upload_rows(ctx(), f) : test::upload_vector(ctx(), std::vector<float>(16));
      vk::Buffer y(ctx(), std::max<size_t>(want.sites.size(), 1) * 16 * 4);
      vk::Sequence seq(ctx());
      const ops::DeviceDownsample& gd = sites.downsample(seq, step.kernel);
      const ops::ConvTerm gterm{x.get(), 16, &gd.map, w.get()};
      ops::sparse_conv(seq, {&gterm, 1}, uint32_t(want.sites.size()), 16, {}, y);
      seq.run();
      if (!n) continue;
      const core::RowMatrix gpu = ops::download_rows(y, want.sites.size(), 16);
      EXPECT_LE(test::relative_error(gpu, want.features), 1e-6) << frames << " frames, " << n << " sites";
    }
  }
}

}  // namespace
}  // namespace flow4d
