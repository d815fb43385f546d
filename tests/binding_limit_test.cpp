// Ops on a device whose maxStorageBufferRange is smaller than their buffers. A real device binds at least
// 128 MiB, which only frames of millions of points exceed; a Context capped at a few KiB sends the same
// ranged and windowed code paths through sizes the suite can afford. Row-local ops must give bitwise the
// same result as on an uncapped device (each row's arithmetic is unchanged); a conv whose input is read
// in windows sums in another order, so it is held to the CPU reference with the conv tolerance.
#include <gtest/gtest.h>

#include <random>

#include "flow4d/error.h"
#include "host_ref/kernel_map.h"
#include "cpu/network.h"
#include "host_ref/point_features.h"
#include "host_ref/voxelize.h"
#include "model/layer_check.h"
#include "model/vulkan_network.h"
#include "model/window_input.h"
#include "ops/hash_table.h"
#include "ops/rows.h"
#include "ops/sort.h"
#include "ops/sparse_conv.h"
#include "ops/vfe.h"
#include "ops/voxelize.h"
#include "sparse/site_set.h"
#include "tests/gpu_test.h"
#include "tests/sparse_util.h"
#include "tests/tiny_model.h"

namespace flow4d {
namespace {

using core::RowMatrix;

constexpr uint64_t kSmallRange = 64 << 10;  // bytes per binding on the capped device
constexpr double kConvTolerance = 1e-5;     // as in sparse_conv_test.cpp

class BindingLimitTest : public test::GpuTest {
 protected:
  // One capped Context for the whole suite (opening a device costs about a second on lavapipe).
  static vk::Context& capped() {
    static vk::Context c({.validation = true, .max_storage_buffer_range = kSmallRange});
    return c;
  }
  void TearDown() override {
    EXPECT_EQ(capped().validation_errors(), 0u);
    EXPECT_EQ(capped().validation_warnings(), 0u);
    test::GpuTest::TearDown();
  }
};

RowMatrix linear_on(vk::Context& ctx, const RowMatrix& x, const RowMatrix& w, const RowMatrix& b,
                    core::Activation act) {
  auto xb = test::upload_rows(ctx, x), wb = test::upload_rows(ctx, w), bb = test::upload_rows(ctx, b);
  vk::Buffer y(ctx, std::max<uint64_t>(4, uint64_t(x.rows()) * w.cols() * 4));
  vk::Sequence seq(ctx);
  ops::linear_rows(seq, *xb, uint32_t(x.rows()), uint32_t(x.cols()), *wb, uint32_t(w.cols()), {bb.get(), act}, y);
  seq.run();
  return test::download_rows(y, x.rows(), w.cols());
}

TEST_F(BindingLimitTest, RunsCoverEveryRowAlignedAndWithinTheLimit) {
  ASSERT_EQ(capped().limits().max_storage_buffer_range, kSmallRange);
  const uint64_t align = capped().limits().storage_offset_alignment;
  for (uint64_t rows : {0ull, 1ull, 1000ull, 123457ull}) {
    for (std::initializer_list<uint64_t> widths : {std::initializer_list<uint64_t>{4}, {36, 64}, {12, 128, 4}}) {
      uint64_t next = 0;
      for (const vk::ElementRange& r : vk::row_ranges(capped(), rows, widths)) {
        EXPECT_EQ(r.first, next);
        EXPECT_GT(r.count, 0u);
        for (uint64_t w : widths) {
          EXPECT_LE(r.count * w, kSmallRange);
          EXPECT_EQ(r.first * w % align, 0u) << "row " << r.first << ", " << w << " bytes a row";
        }
        next = r.first + r.count;
      }
      EXPECT_EQ(next, rows);
    }
  }
  try {
    vk::row_ranges(capped(), 2, {kSmallRange + 4});
    ADD_FAILURE() << "a row wider than the binding limit was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("maxStorageBufferRange"), std::string::npos) << e.what();
  }
}

TEST_F(BindingLimitTest, RowOpsInRangesEqualOneBinding) {
  for (uint32_t n : {0u, 1u, 3000u, 20000u}) {  // 20000 x 32 floats: 40 runs of 64 KiB
    const RowMatrix x = test::random_rows(n, 32, n + 1), w = test::random_rows(32, 32, 2),
                    b = test::random_rows(1, 32, 3);
    const RowMatrix one = linear_on(ctx(), x, w, b, core::Activation::ReLU);
    EXPECT_TRUE(test::bitwise_equal(linear_on(capped(), x, w, b, core::Activation::ReLU), one)) << n << " rows";
    EXPECT_LE(test::relative_error(one, ref::linear_rows(x, w, {b.data(), core::Activation::ReLU})), kConvTolerance);

    const RowMatrix feats = test::random_rows(n, 16, 7), extra = test::random_rows(n, 16, 8);
    std::vector<int32_t> index(n);
    for (uint32_t i = 0; i < n; ++i) index[i] = (i % 5 == 2) ? -1 : int32_t((i * 7919u) % n);
    auto fb = test::upload_rows(capped(), feats), eb = test::upload_rows(capped(), extra);
    auto ib = test::upload_vector(capped(), index);
    vk::Buffer g(capped(), std::max<uint64_t>(4, uint64_t(n) * 64)),
        c(capped(), std::max<uint64_t>(4, uint64_t(n) * 128));
    vk::Sequence seq(capped());
    ops::gather_rows(seq, *fb, 16, *ib, n, g);
    ops::concat_rows(seq, g, 16, *eb, 16, n, c);
    seq.run();
    const RowMatrix gathered = ref::gather_rows(feats, index);
    EXPECT_TRUE(test::bitwise_equal(test::download_rows(g, n, 16), gathered)) << n << " rows";
    EXPECT_TRUE(test::bitwise_equal(test::download_rows(c, n, 32), ref::concat_rows(gathered, extra))) << n << " rows";
  }
}

// Submanifold, pooling and inverse convs whose inputs, maps and outputs all exceed one binding.
TEST_F(BindingLimitTest, ConvsReadTheirInputInWindows) {
  const core::Grid grid{96, 96, 16, 5};
  const auto sites = core::site_set_from_coords(test::surface_coords(grid, 6000, 5), grid);
  const uint32_t n = uint32_t(sites.size());
  ASSERT_GT(uint64_t(n) * 32 * 4, 8 * kSmallRange);  // the 32-channel input takes several windows
  auto keys = std::shared_ptr<vk::Buffer>(test::upload_vector(capped(), sites.keys));
  sparse::SiteSet gsites(grid, n, keys);
  const core::KernelShape spatial{{3, 3, 3, 1}}, stride{{2, 2, 2, 1}};
  vk::Sequence seq(capped());
  const auto& gmap = gsites.submanifold(seq, spatial);
  const auto& gdown = gsites.downsample(seq, stride);
  const auto& ginv = gsites.inverse(seq, stride);
  seq.run();
  const core::KernelMap map = ref::submanifold_map(sites, spatial);
  const ref::Downsample down = ref::downsample(sites, stride);
  const core::KernelMap inv = ref::inverse_map(down);
  ASSERT_EQ(gdown.n_out, down.out.size());

  const std::vector<float> bias(64, 0.05f);
  struct Case {
    const core::KernelMap* map;
    const ops::DeviceKernelMap* gmap;
    uint32_t n_in, cin, cout;
    const char* what;
  };
  const Case cases[] = {{&map, &gmap, n, 32, 32, "submanifold"},
                        {&down.map, &gdown.map, n, 32, 64, "pooling"},
                        {&inv, &ginv, gdown.n_out, 64, 32, "inverse"}};
  uint32_t seed = 40;
  for (const Case& c : cases) {
    const RowMatrix x = test::random_rows(c.n_in, c.cin, seed++);
    const core::ConvWeights w = test::random_weights(c.map->K, c.cin, c.cout, seed++);
    const ref::Epilogue epi{bias.data(), core::Activation::LeakyReLU, 0.01f};
    const ref::ConvTerm term{&x, c.map, &w};
    const RowMatrix cpu = ref::sparse_conv({&term, 1}, epi);
    auto xb = test::upload_rows(capped(), x), wb = test::upload_rows(capped(), w.w);
    auto bb = test::upload_vector(capped(), bias);
    vk::Buffer y(capped(), uint64_t(c.map->n_out) * c.cout * 4);
    const ops::ConvTerm gterm{xb.get(), c.cin, c.gmap, wb.get()};
    vk::Sequence s(capped());
    ops::sparse_conv(s, {&gterm, 1}, c.map->n_out, c.cout, {bb.get(), epi.act, epi.slope}, y);
    s.run();
    EXPECT_LE(test::relative_error(test::download_rows(y, c.map->n_out, c.cout), cpu), kConvTolerance) << c.what;
  }
}

ref::Voxelization voxelize_points(vk::Context& ctx, const std::vector<std::vector<float>>& frames,
                                  const core::VoxelSpec& spec, RowMatrix* voxel, RowMatrix* point, const RowMatrix& w,
                                  const RowMatrix& b, uint32_t channels = 0) {
  std::vector<core::FramePoints> fp;
  for (uint32_t t = 0; t < frames.size(); ++t) fp.push_back({frames[t], core::Transform::identity(), t});
  vk::Sequence seq(ctx);
  ops::DeviceVoxelization v = ops::voxelize(seq, fp, spec);
  auto wb = test::upload_rows(ctx, w), bb = test::upload_rows(ctx, b);
  vk::Buffer vb(ctx, std::max<uint64_t>(4, uint64_t(v.n_sites) * 64)),
      pb(ctx, std::max<uint64_t>(4, uint64_t(v.n_points) * 64));
  ops::voxel_features(seq, v, spec, *wb, *bb, 16, vb, channels);
  ops::point_features(seq, v, spec, *wb, *bb, 16, 0, v.n_points, pb);
  seq.run();
  *voxel = test::download_rows(vb, v.n_sites, 16);
  *point = test::download_rows(pb, v.n_points, 16);
  return ops::to_host(v);
}

// The fused VFE against its definition (features -> Linear + ReLU -> mean), from empty to 60 k points, and
// the same bits for every number of channels an invocation computes.
TEST_F(BindingLimitTest, FusedVoxelFeaturesMatchTheirDefinition) {
  core::VoxelSpec spec;
  spec.frames = 2;
  const RowMatrix w = test::random_rows(9, 16, 11), b = test::random_rows(1, 16, 12);
  // Sort slots and coordinates of 60 k points are bound whole (at most 1 MiB); voxel and point rows are wider.
  vk::Context capped_vfe({.validation = true, .max_storage_buffer_range = 1 << 20});
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> xy(-30.0f, 30.0f), z(-2.0f, 2.0f);
  for (size_t n : {0, 1, 2000, 30000}) {
    std::vector<std::vector<float>> frames(2);
    for (auto& f : frames)
      for (size_t i = 0; i < n; ++i) f.insert(f.end(), {xy(rng) * 0.3f, xy(rng) * 0.3f, z(rng)});  // several per voxel
    RowMatrix voxel, point, cvoxel, cpoint;
    const ref::Voxelization host = voxelize_points(ctx(), frames, spec, &voxel, &point, w, b);
    voxelize_points(capped_vfe, frames, spec, &cvoxel, &cpoint, w, b);
    const RowMatrix want = ref::voxel_features(host, spec, w, b.data());
    EXPECT_LE(test::relative_error(voxel, want), 1e-5) << n << " points a frame";
    EXPECT_LE(test::relative_error(
                  point, ref::linear_rows(ref::vfe_features(host, spec), w, {b.data(), core::Activation::ReLU})),
              1e-5);
    EXPECT_TRUE(test::bitwise_equal(cvoxel, voxel)) << n << " points a frame";
    EXPECT_TRUE(test::bitwise_equal(cpoint, point)) << n << " points a frame";
    if (n == 30000) {
      EXPECT_GT(uint64_t(voxel.size()) * 4, 1u << 20) << "the test no longer needs ranges";
    }
    for (uint32_t channels : {1u, 2u, 4u, 8u, 16u}) {
      voxelize_points(ctx(), frames, spec, &cvoxel, &cpoint, w, b, channels);
      EXPECT_TRUE(test::bitwise_equal(cvoxel, voxel))
          << n << " points a frame, " << channels << " channels an invocation";
    }
  }
  {
    vk::Sequence seq(ctx());
    vk::Buffer w3(ctx(), 9 * 16 * 4), b3(ctx(), 64), out(ctx(), 64);
    const std::vector<float> one{0.5f, 0.5f, 0.5f};
    const std::vector<core::FramePoints> fp{{one, core::Transform::identity(), 0}};
    const ops::DeviceVoxelization v = ops::voxelize(seq, fp, spec);
    EXPECT_THROW(ops::voxel_features(seq, v, spec, w3, b3, 16, out, 3), Error) << "3 does not divide 16";
  }
  EXPECT_EQ(capped_vfe.validation_errors() + capped_vfe.validation_warnings(), 0u);
}

// The whole network with every binding wider than 8-byte sort slots and 12-byte points in ranges.
TEST_F(BindingLimitTest, WholeModelUnderASmallBindingLimitMatchesTheCpu) {
  const test::TinyModel tiny = test::tiny_two_frame_model();
  const model::ModelGraph& g = tiny.graph;
  const model::ModelInput& in = tiny.input;
  uint64_t points = 0;
  for (const auto& f : in.points) points += f.size() / 3;
  // The smallest limit the whole-bound buffers (sort slots, point coordinates) allow.
  uint64_t range = std::max<uint64_t>(uint64_t(ops::sort_capacity(uint32_t(points))) * 8, points * 12);
  range = (range + 255) / 256 * 256;
  vk::Context small({.validation = true, .max_storage_buffer_range = range});
  model::VulkanNetwork capped_net(small, g), full_net(ctx(), g);
  const model::ModelOutput a = capped_net.run(in, true), full = full_net.run(in, true),
                           cpu = cpu::run_flow4d_cpu(g, in, true);
  EXPECT_GT(a.layers.at("point features").size() * 4, int64_t(range)) << "the test no longer needs ranges";
  EXPECT_EQ(a.pc0_site, cpu.pc0_site);
  for (const auto& l : model::compare_layers(g, a, cpu)) EXPECT_LE(l.max_rel, 1e-4) << l.name;
  for (const auto& l : model::compare_layers(g, a, full)) EXPECT_LE(l.max_rel, 1e-5) << l.name;
  EXPECT_EQ(small.validation_errors(), 0u);
  EXPECT_EQ(small.validation_warnings(), 0u);
}

TEST_F(BindingLimitTest, AWindowTooLargeToVoxelizeIsRefusedUpFront) {
  const std::vector<float> pts(3 * (kSmallRange / 8 + 1), 1.0f);  // more sort slots than one binding holds
  const core::FramePoints f[1] = {{pts, core::Transform::identity(), 0}};
  core::VoxelSpec spec;
  spec.frames = 1;
  vk::Sequence seq(capped());
  try {
    ops::voxelize(seq, f, spec);
    ADD_FAILURE() << "a window beyond the binding limit was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--max-points"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace flow4d
