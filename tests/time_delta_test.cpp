// DeltaFlow's delta (host_ref/time_delta.h): the definition against the formula written out by hand, and
// the device against the definition, bit for bit (tolerance 0: every operation is exactly rounded and none
// is fused on either side), from no site to 200 k sites.
#include <gtest/gtest.h>

#include "flow4d/error.h"
#include "host_ref/time_delta.h"
#include "ops/rows.h"
#include "ops/time_delta.h"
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

class TimeDeltaGpuTest : public test::GpuTest {};

TEST_F(TimeDeltaGpuTest, TheDeviceGivesTheDefinitionsBits) {
  for (const uint32_t frames : {2u, 5u})
    for (const uint32_t channels : {16u, 3u})
      for (const size_t n : {size_t(0), size_t(1), size_t(7), size_t(1000), size_t(200000)}) {
        const Grid g{96, 96, 12, frames};  // small enough that frames share (x, y, z) sites
        const core::SiteSet s = core::site_set_from_coords(test::random_coords(g, n, uint32_t(n + frames)), g);
        const core::RowMatrix f = test::random_rows(s.size(), channels, uint32_t(n) + channels);
        const std::vector<float> c = ref::delta_coefficients(frames, 0.4);
        const ref::TimeDelta want = ref::time_delta(s, f, c);
        const size_t m = std::max<size_t>(s.size(), 1);
        auto keys = test::upload_vector(ctx(), s.keys.empty() ? std::vector<uint32_t>{0} : s.keys);
        auto rows = s.size() ? ops::upload_rows(ctx(), f) : test::upload_vector(ctx(), std::vector<float>(channels));
        auto coefficients = test::upload_vector(ctx(), c);
        vk::Buffer out_keys(ctx(), m * 4), out_rows(ctx(), m * channels * 4), count(ctx(), 4);
        vk::Sequence seq(ctx());
        ops::time_delta(seq, *keys, *rows, uint32_t(s.size()), channels, frames, *coefficients,
                        {&out_keys, &out_rows, vk::BufferRange(count, 0, 4)});
        seq.run();
        const uint32_t got = count.download_as<uint32_t>(1)[0];
        ASSERT_EQ(got, want.sites.size()) << frames << " frames, " << n << " sites";
        if (got == 0) continue;
        EXPECT_EQ(out_keys.download_as<uint32_t>(got), want.sites.keys) << frames << " frames, " << n << " sites";
        EXPECT_TRUE(test::bitwise_equal(ops::download_rows(out_rows, got, channels), want.features))
            << frames << " frames, " << channels << " channels, " << n << " sites";
      }
}

}  // namespace
}  // namespace flow4d
