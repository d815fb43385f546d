// Float16 storage (ops::ConvStorage, shaders/sparse_conv_f16.comp) against its CPU twin
// ref::sparse_conv_half_storage: from empty to a few thousand sites, one term and several, float16 and
// float32 outputs, multi-pass convs (offset groups, two terms, a shortcut) whose partial sums stay float32.
// Tolerances: a float32 output within 1e-5 of the twin (the float32 convs' bound: only the summation
// order differs); a float16 output within one float16 step (2^-10 relative, 1e-3 of the output's scale),
// which the twin and the device can land on either side of when their float32 sums differ in the last bit.
// The whole 5-frame network in float16 storage against the float32 CPU executor: every layer within 1e-2
// of its scale and the flow within 1e-3 m (measured: see FLOAT16_NETWORK below), bitwise repeatable.
#include <gtest/gtest.h>

#include <cmath>

#include "flow4d/error.h"
#include "host_ref/kernel_map.h"
#include "host_ref/sparse_conv.h"
#include "ops/rows.h"
#include "model/layer_check.h"
#include "model/weights.h"
#include "model/window_input.h"
#include "model/vulkan_network.h"
#include "cpu/network.h"
#include "ops/sparse_conv.h"
#include "sparse/site_set.h"
#include "tests/gpu_test.h"
#include "tests/sparse_util.h"
#include "tests/tiny_model.h"

namespace flow4d {
namespace {

using core::Grid;
using core::KernelShape;
using core::RowMatrix;

constexpr double kFloat32Output = 1e-5, kFloat16Output = 1e-3;

// Share of values that differ from the twin at all: a float16 output rounds the same float32 sum the same
// way except where the two sums straddle a rounding boundary, so this stays near 0; rounding partial sums
// (a multi-pass conv that kept them in float16) would change a large share.
double share_differing(const RowMatrix& got, const RowMatrix& twin) {
  if (got.size() == 0) return 0;
  size_t differ = 0;
  for (Eigen::Index i = 0; i < got.size(); ++i) differ += got.data()[i] != twin.data()[i];
  return double(differ) / double(got.size());
}

struct HalfCase {
  std::vector<RowMatrix> xs;
  std::vector<bool> x_half;  // per term: stored as float16
  std::vector<core::ConvWeights> ws;
  std::vector<const core::KernelMap*> maps;  // nullptr: identity
  std::vector<const ops::DeviceKernelMap*> gmaps;
  bool y_half = true;
  uint32_t n_out = 0;
};

class SparseConvHalfTest : public test::GpuTest {
 protected:
  void SetUp() override {
    test::GpuTest::SetUp();
    if (!IsSkipped() && !ctx().info().storage_buffer_16bit)
      GTEST_SKIP() << ctx().info().name << " has no 16-bit storage";
  }

  // The device's result and the twin's for one case, with a LeakyReLU epilogue and bias.
  std::pair<RowMatrix, RowMatrix> both(const HalfCase& c) {
    const uint32_t cout = c.ws[0].cout;
    const std::vector<float> bias(cout, 0.125f);
    const ref::Epilogue epi{bias.data(), core::Activation::LeakyReLU, 0.1f};
    std::vector<ref::ConvTerm> terms;
    std::vector<bool> keep32;
    for (size_t j = 0; j < c.xs.size(); ++j) {
      terms.push_back({&c.xs[j], c.maps[j], &c.ws[j]});
      keep32.push_back(!c.x_half[j]);
    }
    const RowMatrix twin = ref::sparse_conv_half_storage(terms, epi, c.y_half, keep32);

    std::vector<std::unique_ptr<vk::Buffer>> xb, wb;
    std::vector<ops::ConvTerm> gterms;
    for (size_t j = 0; j < c.xs.size(); ++j) {
      xb.push_back(c.x_half[j] ? ops::upload_rows_half(ctx(), c.xs[j]) : test::upload_rows(ctx(), c.xs[j]));
      wb.push_back(ops::upload_rows_half(ctx(), c.ws[j].w));
      gterms.push_back({xb.back().get(), c.ws[j].cin, c.gmaps[j], wb.back().get(), bool(c.x_half[j])});
    }
    vk::Buffer b(ctx(), cout * 4);
    b.upload(bias.data(), cout * 4);
    const uint64_t rows = std::max<uint32_t>(c.n_out, 1);
    vk::Buffer y(ctx(), rows * cout * (c.y_half ? 2 : 4)), partial(ctx(), rows * cout * 4);
    vk::Sequence seq(ctx());
    ops::sparse_conv(seq, gterms, c.n_out, cout, {&b, epi.act, epi.slope}, y, {}, {true, c.y_half, &partial});
    seq.run();
    const RowMatrix got = c.y_half ? ops::download_rows_half(y, c.n_out, cout) : test::download_rows(y, c.n_out, cout);
    return {got, twin};
  }
};

TEST_F(SparseConvHalfTest, MatchesItsTwinFromEmptyToLarge) {
  for (size_t approx : {size_t(0), size_t(40), size_t(3000)}) {
    const Grid g{64, 64, 12, 3};
    const auto cpu_sites = core::site_set_from_coords(test::surface_coords(g, approx, 7), g);
    sparse::SiteSet sites(g, uint32_t(cpu_sites.size()), test::upload_vector(ctx(), cpu_sites.keys));
    vk::Sequence seq(ctx());
    const KernelShape spatial{{3, 3, 3, 1}};
    const auto& gmap = sites.submanifold(seq, spatial);
    seq.run();
    const core::KernelMap map = ref::submanifold_map(cpu_sites, spatial);
    const uint32_t n = uint32_t(cpu_sites.size());
    for (bool y_half : {true, false}) {
      HalfCase c;
      c.xs = {test::random_rows(n, 32, 11)};
      c.x_half = {true};
      c.ws = {test::random_weights(27, 32, 16, 12)};
      c.maps = {&map};
      c.gmaps = {&gmap};
      c.y_half = y_half;
      c.n_out = n;
      const auto [got, twin] = both(c);
      const std::string what = std::to_string(n) + " sites, " + (y_half ? "float16" : "float32") + " output";
      EXPECT_LE(test::relative_error(got, twin), y_half ? kFloat16Output : kFloat32Output) << what;
      if (y_half) {
        EXPECT_LE(share_differing(got, twin), 0.01) << what;
      }
      if (n > 1000) {  // the rounding is real: the float32 conv of unrounded data differs by more than float32 noise
        const ref::ConvTerm exact{&c.xs[0], &map, &c.ws[0]};
        const std::vector<float> bias(16, 0.125f);
        const RowMatrix f32 = ref::sparse_conv({&exact, 1}, {bias.data(), core::Activation::LeakyReLU, 0.1f});
        EXPECT_GT(test::relative_error(got, f32), 1e-4) << what;
        EXPECT_LT(test::relative_error(got, f32), 1e-2) << what;
      }
    }
  }
}

// Two terms (a float32 and a float16 input) and a float16 shortcut through the identity map: several passes
// whose running sums stay in the float32 partial buffer until the last one rounds.
TEST_F(SparseConvHalfTest, SeveralTermsKeepFloat32PartialSums) {
  const Grid g{48, 48, 10, 3};
  const auto cpu_sites = core::site_set_from_coords(test::surface_coords(g, 2500, 5), g);
  sparse::SiteSet sites(g, uint32_t(cpu_sites.size()), test::upload_vector(ctx(), cpu_sites.keys));
  vk::Sequence seq(ctx());
  const KernelShape temporal{{1, 1, 1, 3}};
  const auto& gmap = sites.submanifold(seq, temporal);
  seq.run();
  const core::KernelMap map = ref::submanifold_map(cpu_sites, temporal);
  const uint32_t n = uint32_t(cpu_sites.size());
  for (bool y_half : {true, false}) {
    HalfCase c;
    c.xs = {test::random_rows(n, 16, 21), test::random_rows(n, 32, 22), test::random_rows(n, 16, 23)};
    c.x_half = {false, true, true};
    c.ws = {test::random_weights(3, 16, 16, 24), test::random_weights(3, 32, 16, 25),
            test::random_weights(1, 16, 16, 26)};
    c.maps = {&map, &map, nullptr};
    c.gmaps = {&gmap, &gmap, nullptr};
    c.y_half = y_half;
    c.n_out = n;
    const auto [got, twin] = both(c);
    EXPECT_LE(test::relative_error(got, twin), y_half ? kFloat16Output : kFloat32Output)
        << (y_half ? "float16" : "float32");
    if (y_half) {
      EXPECT_LE(share_differing(got, twin), 0.01);
    }
  }
}

TEST_F(SparseConvHalfTest, BadStorageIsRefused) {
  vk::Buffer x(ctx(), 64 * 16 * 2), w(ctx(), 16 * 16 * 2), y(ctx(), 64 * 16 * 2);
  vk::Sequence seq(ctx());
  const ops::ConvTerm t{&x, 16, nullptr, &w, true};
  EXPECT_THROW(ops::sparse_conv(seq, {&t, 1}, 64, 16, {}, y), Error) << "a float16 input without half storage";
  EXPECT_THROW(ops::sparse_conv(seq, {&t, 1}, 64, 16, {}, y, {}, {false, true, nullptr}), Error)
      << "float16 y, float32 weights";
  const ops::ConvTerm two[2] = {t, t};
  EXPECT_THROW(ops::sparse_conv(seq, two, 64, 16, {}, y, {}, {true, true, nullptr}), Error)
      << "two passes need partial sums";
  vk::Buffer small(ctx(), 64 * 16 * 2 - 4);
  EXPECT_THROW(ops::sparse_conv(seq, {&t, 1}, 64, 16, {}, small, {}, {true, true, nullptr}), Error) << "y too small";
  seq.run();
}

TEST_F(SparseConvHalfTest, FiveFrameNetworkStaysNearTheFloat32Cpu) {
  const test::TinyWindow w = test::tiny_five_frame_window(1);
  model::ModelConfig cfg;
  const model::ModelGraph g = model::untrained_graph(cfg, 9);
  const model::ModelInput in = model::prepare_input(w.window, cfg);
  model::VulkanNetwork gpu(ctx(), g, true);
  const model::ModelOutput half = gpu.run(in, true), cpu = cpu::run_flow4d_cpu(g, in, true);
  double worst = 0;
  for (const auto& l : model::compare_layers(g, half, cpu)) {
    EXPECT_LE(l.max_rel, 1e-2) << l.name;
    worst = std::max(worst, l.max_rel);
  }
  EXPECT_GT(worst, 1e-5) << "float16 storage should differ from float32 beyond float32 rounding";
  const double flow = model::max_abs_diff(half.residual, cpu.residual);
  std::fprintf(stderr, "FLOAT16_NETWORK: worst layer %.3g of its scale, flow %.3g m\n", worst, flow);
  EXPECT_LE(flow, 1e-3);
  EXPECT_EQ(gpu.run(in).residual, half.residual)
      << "repeatable bit for bit, with slots shared as a lean run shares them";
}

}  // namespace
}  // namespace flow4d
