// The order a tiled conv visits its output rows in (host_ref/conv_tiles.h, ops/conv_order.h): the GPU's
// orders equal their CPU definition exactly, they bring the pairs a conv issues near the real ones, and a
// conv walked in them gives the same bits as one in the natural order (and the CPU's result within the
// conv tolerance), also when a small binding limit splits the weights inside an offset group.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "flow4d/error.h"

#include "host_ref/conv_tiles.h"
#include "host_ref/kernel_map.h"
#include "host_ref/sparse_conv.h"
#include "ops/conv_order.h"
#include "ops/sparse_conv.h"
#include "sparse/site_set.h"
#include "tests/bitwise.h"
#include "tests/gpu_test.h"
#include "tests/sparse_util.h"

namespace flow4d {
namespace {

using core::Grid;
using core::KernelShape;
using core::RowMatrix;

constexpr double kTolerance = 1e-5;  // as the other conv tests: max abs error relative to the output scale

std::unique_ptr<sparse::SiteSet> upload_sites(vk::Context& ctx, const core::SiteSet& s) {
  return std::make_unique<sparse::SiteSet>(s.grid, uint32_t(s.size()), test::upload_vector(ctx, s.keys));
}

// The same map without orders: the natural walk.
ops::DeviceKernelMap natural_copy(vk::Context& ctx, const core::KernelMap& m) {
  ops::DeviceKernelMap d;
  d.n_out = m.n_out;
  d.K = m.K;
  d.table = std::make_unique<vk::Buffer>(ctx, std::max<uint64_t>(4, m.table.size() * 4));
  if (!m.table.empty()) d.table->upload(m.table);
  return d;
}

void expect_orders_equal(const ops::DeviceKernelMap& gpu, const core::KernelMap& cpu, const std::string& what) {
  const auto groups = ref::offset_groups(cpu.K);
  ASSERT_EQ(gpu.orders.size(), cpu.n_out ? groups.size() : 0u) << what;
  for (size_t g = 0; g < gpu.orders.size(); ++g) {
    const ref::OffsetGroup group = groups[g];
    EXPECT_EQ(gpu.orders[g].group.first, group.first) << what;
    EXPECT_EQ(gpu.orders[g].group.count, group.count) << what;
    const auto pairs = gpu.orders[g].pairs->download_as<uint32_t>(size_t(cpu.n_out) * 2);
    const std::vector<uint32_t> order = ref::conv_row_order(cpu, group);
    std::vector<uint32_t> want;
    for (uint32_t o : order) want.insert(want.end(), {ref::offset_mask(cpu, o, group), o});
    EXPECT_EQ(pairs, want) << what << ", group " << g;
  }
}

class ConvOrderTest : public test::GpuTest {
 protected:
  // conv over one term on the GPU through `map` (any walk), and on the CPU.
  RowMatrix gpu_conv(vk::Context& c, const RowMatrix& x, const ops::DeviceKernelMap& map, const core::ConvWeights& w,
                     const ref::Epilogue& epi) {
    auto xb = test::upload_rows(c, x);
    auto wb = test::upload_rows(c, w.w);
    std::unique_ptr<vk::Buffer> bias;
    if (epi.bias) {
      bias = std::make_unique<vk::Buffer>(c, w.cout * 4);
      bias->upload(epi.bias, w.cout * 4);
    }
    vk::Buffer y(c, std::max<uint64_t>(4, uint64_t(map.n_out) * w.cout * 4));
    const ops::ConvTerm term{xb.get(), w.cin, &map, wb.get()};
    vk::Sequence seq(c);
    ops::sparse_conv(seq, {&term, 1}, map.n_out, w.cout, {bias.get(), epi.act, epi.slope}, y);
    seq.run();
    return test::download_rows(y, map.n_out, w.cout);
  }

  // The GPU conv in mask order and in the natural order give the same bits and the CPU's result.
  void expect_order_changes_no_bit(vk::Context& c, const RowMatrix& x, const ops::DeviceKernelMap& ordered,
                                   const core::KernelMap& cpu_map, const core::ConvWeights& w,
                                   const std::string& what) {
    const std::vector<float> bias(w.cout, 0.25f);
    const ref::Epilogue epi{bias.data(), core::Activation::LeakyReLU, 0.1f};
    const ops::DeviceKernelMap natural = natural_copy(c, cpu_map);
    const RowMatrix a = gpu_conv(c, x, ordered, w, epi), b = gpu_conv(c, x, natural, w, epi);
    EXPECT_TRUE(test::bitwise_equal(a, b)) << what;
    const ref::ConvTerm term{&x, &cpu_map, &w};
    EXPECT_LE(test::relative_error(a, ref::sparse_conv({&term, 1}, epi)), kTolerance) << what;
  }
};

TEST(ConvOrderRefTest, GroupsCoverTheKernelInRunsOfAtMostNine) {
  for (uint32_t K : {1u, 3u, 8u, 16u, 17u, 27u, 81u}) {
    uint32_t next = 0;
    for (const ref::OffsetGroup& g : ref::offset_groups(K)) {
      EXPECT_EQ(g.first, next);
      EXPECT_GE(g.count, 1u);
      EXPECT_LE(g.count, ref::kMaxGroupOffsets);
      next += g.count;
    }
    EXPECT_EQ(next, K);
  }
  EXPECT_EQ(ref::offset_groups(27).size(), 3u);
  EXPECT_EQ(ref::offset_groups(8).size(), 1u) << "a 2x2x2x1 pooling is one group";
}

// What the orders are for: on LiDAR-like sites, tiles of 16 rows issue at most 1.2x the real pairs in
// mask order (1.01-1.12 measured on the AV2 sample's maps), against up to 3.5x in the natural order.
TEST(ConvOrderRefTest, MaskOrderIssuesNearlyOnlyRealPairs) {
  const Grid g{128, 128, 16, 5};
  const auto sites = core::site_set_from_coords(test::surface_coords(g, 20000, 5), g);
  const ref::Downsample down = ref::downsample(sites, {{2, 2, 2, 1}});
  const core::KernelMap maps[] = {ref::submanifold_map(sites, {{3, 3, 3, 1}}), down.map, ref::inverse_map(down)};
  for (const core::KernelMap& m : maps) {
    uint64_t natural = 0, sorted = 0;
    for (const ref::OffsetGroup& group : ref::offset_groups(m.K)) {
      natural += ref::issued_pairs(m, group, {}, ops::kConvRowsPerTile);
      sorted += ref::issued_pairs(m, group, ref::conv_row_order(m, group), ops::kConvRowsPerTile);
    }
    const double real = double(ref::real_pairs(m));
    EXPECT_LE(sorted, 1.2 * real) << "K " << m.K;
    EXPECT_GT(natural, sorted) << "K " << m.K;
    EXPECT_GE(double(sorted), real) << "a tile cannot issue fewer pairs than it has";
  }
}

// The spread is a permutation of the row groups for every count, and any contiguous share of the
// workgroups (a lavapipe thread's, for 2 to 8 threads) takes row groups from the whole range: their mean
// is within a tenth of the range's middle, where the linear walk's first share is a quarter of the way.
TEST(ConvOrderRefTest, SpreadGroupsPermuteAndSpreadEveryShare) {
  for (uint32_t n = 1; n <= 700; ++n) {
    std::vector<uint8_t> seen(n, 0);
    for (uint32_t g = 0; g < n; ++g) {
      const uint32_t s = ref::spread_group(g, n);
      ASSERT_LT(s, n) << g << " of " << n;
      ASSERT_FALSE(seen[s]) << "row group " << s << " twice, n " << n;
      seen[s] = 1;
    }
  }
  for (uint32_t n : {160u, 203u, 1000u, 4099u}) {
    for (uint32_t threads : {2u, 3u, 4u, 8u}) {
      for (uint32_t t = 0; t < threads; ++t) {
        const uint32_t first = n / threads * t, last = t + 1 == threads ? n : n / threads * (t + 1);
        double mean = 0;
        for (uint32_t g = first; g < last; ++g) mean += ref::spread_group(g, n);
        mean /= double(last - first);
        EXPECT_NEAR(mean, (n - 1) / 2.0, 0.1 * n) << n << " groups, thread " << t << " of " << threads;
      }
    }
  }
  EXPECT_EQ(ref::spread_group(0, 1), 0u);
  EXPECT_EQ(ref::spread_group(1, 40), 16u) << "the second workgroup takes the next table row's first group";
}

// Spread and linear workgroups compute the same rows with the same sums: the same bits, every row written
// (the output starts as NaN), for 1 to 39 row groups along the rows' axis in both layouts (row lanes: one
// and two channel blocks; classic), and with a live count that ends inside a row group (exactly that many
// rows computed).
TEST_F(ConvOrderTest, SpreadGroupsChangeNoBit) {
  const Grid g{256, 256, 16, 5};
  const std::vector<uint32_t> cin_cout = {16, 16, 32, 64};
  for (size_t n : {size_t(200), size_t(8192), size_t(19500)}) {
    const auto cpu_sites = core::site_set_from_coords(test::surface_coords(g, n, 31), g);
    const uint32_t rows = uint32_t(cpu_sites.size());
    auto sites = upload_sites(ctx(), cpu_sites);
    const std::vector<uint32_t> counts = {rows - rows / 3};
    vk::Sequence seq(ctx());
    const auto& map = sites->submanifold(seq, {{3, 3, 3, 1}});
    seq.run();
    ASSERT_FALSE(map.orders.empty());
    ops::LiveRows live{std::shared_ptr<vk::Buffer>(test::upload_vector(ctx(), counts)), 0};
    for (size_t c = 0; c < cin_cout.size(); c += 2) {
      const uint32_t cin = cin_cout[c], cout = cin_cout[c + 1];
      auto x = test::upload_rows(ctx(), test::random_rows(rows, cin, 32));
      auto w = test::upload_rows(ctx(), test::random_weights(27, cin, cout, 33).w);
      const ops::ConvTerm term{x.get(), cin, &map, w.get()};
      for (const ops::ConvVariant variant :
           {ops::default_conv_variant(ctx()), ops::conv_variant_from_name("r16w32o")}) {
        for (const bool with_live : {false, true}) {
          auto run = [&](const char* groups) {
            test::RuntimeSwitch chosen(ctx(), [&](core::RuntimeOptions& o) { o.conv_groups = groups; });
            vk::Buffer y(ctx(), uint64_t(rows) * cout * 4);
            vk::Sequence conv(ctx());
            conv.fill(y, 0x7FC00000u);
            ops::sparse_conv(conv, {&term, 1}, rows, cout, {}, y, variant, {}, with_live ? live : ops::LiveRows{});
            conv.run();
            return y.download_as<float>(size_t(rows) * cout);
          };
          SCOPED_TRACE(variant.name() + ", " + std::to_string(rows) + " rows, " + std::to_string(cin) + " -> " +
                       std::to_string(cout) + (with_live ? ", live count" : ""));
          const std::vector<float> linear = run("linear"), spread = run("spread");
          EXPECT_TRUE(test::bitwise_equal(std::span<const float>(linear), std::span<const float>(spread)));
          // With a live count the first counts[0] rows of the visiting order are computed (this map's orders
          // were built without one, so those are not rows 0 ..): every other row stays NaN.
          const size_t skipped = size_t(with_live ? rows - counts[0] : 0) * cout;
          EXPECT_EQ(size_t(std::count_if(spread.begin(), spread.end(), [](float v) { return std::isnan(v); })),
                    skipped);
        }
      }
    }
  }
  test::RuntimeSwitch sideways(ctx(), [](core::RuntimeOptions& o) { o.conv_groups = "sideways"; });
  EXPECT_THROW(ops::spreads_row_groups(ctx()), Error);
}

TEST_F(ConvOrderTest, GpuOrdersEqualTheirDefinitionFromEmptyToLarge) {
  for (size_t n : {size_t(0), size_t(1), size_t(2000), size_t(60000)}) {
    const Grid g{256, 256, 16, 5};
    const auto cpu_sites = core::site_set_from_coords(test::surface_coords(g, n, 7), g);
    auto sites = upload_sites(ctx(), cpu_sites);
    vk::Sequence seq(ctx());
    const KernelShape spatial{{3, 3, 3, 1}}, full{{3, 3, 3, 3}}, temporal{{1, 1, 1, 3}}, stride{{2, 2, 2, 1}};
    const auto& gs = sites->submanifold(seq, spatial);
    const auto& gf = sites->submanifold(seq, full);
    const auto& gt = sites->submanifold(seq, temporal);
    const auto& gd = sites->downsample(seq, stride);
    const auto& gi = sites->inverse(seq, stride);
    seq.run();
    const std::string at = " at " + std::to_string(cpu_sites.size()) + " sites";
    expect_orders_equal(gs, ref::submanifold_map(cpu_sites, spatial), "(3,3,3,1)" + at);
    expect_orders_equal(gf, ref::submanifold_map(cpu_sites, full), "(3,3,3,3)" + at);
    const ref::Downsample d = ref::downsample(cpu_sites, stride);
    expect_orders_equal(gd.map, d.map, "pooling" + at);
    expect_orders_equal(gi, ref::inverse_map(d), "inverse" + at);
    EXPECT_TRUE(gt.orders.empty()) << "3-offset kernels keep the natural order (measured faster)";
  }
}

TEST_F(ConvOrderTest, MaskOrderChangesNoBit) {
  const Grid g{128, 128, 16, 5};
  const auto cpu_sites = core::site_set_from_coords(test::surface_coords(g, 12000, 9), g);
  auto sites = upload_sites(ctx(), cpu_sites);
  vk::Sequence seq(ctx());
  const KernelShape spatial{{3, 3, 3, 1}}, stride{{2, 2, 2, 1}};
  const auto& gs = sites->submanifold(seq, spatial);
  const auto& gd = sites->downsample(seq, stride);
  const auto& gi = sites->inverse(seq, stride);
  seq.run();
  const ref::Downsample d = ref::downsample(cpu_sites, stride);
  const uint32_t n = uint32_t(cpu_sites.size()), coarse = uint32_t(d.out.size());
  expect_order_changes_no_bit(ctx(), test::random_rows(n, 16, 1), gs, ref::submanifold_map(cpu_sites, spatial),
                              test::random_weights(27, 16, 16, 2), "(3,3,3,1) 16 -> 16");
  expect_order_changes_no_bit(ctx(), test::random_rows(n, 64, 3), gs, ref::submanifold_map(cpu_sites, spatial),
                              test::random_weights(27, 64, 64, 4), "(3,3,3,1) 64 -> 64");
  expect_order_changes_no_bit(ctx(), test::random_rows(n, 32, 5), gd.map, d.map, test::random_weights(8, 32, 64, 6),
                              "pooling");
  expect_order_changes_no_bit(ctx(), test::random_rows(coarse, 64, 7), gi, ref::inverse_map(d),
                              test::random_weights(8, 64, 32, 8), "inverse");
}

// A site set held at a guessed size (model/vulkan_network.h) lives only to a count on the device: its maps'
// orders put the rows past it last (in row order, keyed above every mask), and a conv with that count
// computes the rows before it exactly as without one and never writes the rest. Live counts from none to
// past the end, in the mask order (K 27) and the natural one (identity and K 3 terms).
TEST_F(ConvOrderTest, RowsPastTheLiveCountComeLastAndAreNotComputed) {
  const Grid g{128, 128, 16, 5};
  const auto cpu_sites = core::site_set_from_coords(test::surface_coords(g, 3000, 21), g);
  const uint32_t n = uint32_t(cpu_sites.size());
  const KernelShape spatial{{3, 3, 3, 1}}, temporal{{1, 1, 1, 3}};
  const core::KernelMap cpu_map = ref::submanifold_map(cpu_sites, spatial);
  const RowMatrix x = test::random_rows(n, 16, 22);
  const core::ConvWeights w = test::random_weights(27, 16, 16, 23), w3 = test::random_weights(3, 16, 16, 24),
                          w1 = test::random_weights(1, 16, 16, 25);
  const std::vector<float> bias(16, 0.5f);
  for (uint32_t live : {0u, n / 3, n, n + 7}) {
    SCOPED_TRACE("live " + std::to_string(live) + " of " + std::to_string(n));
    auto sites = upload_sites(ctx(), cpu_sites);
    const std::vector<uint32_t> counts = {12345, live};
    sites->set_live({std::shared_ptr<vk::Buffer>(test::upload_vector(ctx(), counts)), 1});
    vk::Sequence seq(ctx());
    const auto& gs = sites->submanifold(seq, spatial);
    const auto& gt = sites->submanifold(seq, temporal);
    seq.run();
    ASSERT_TRUE(gt.orders.empty()) << "3 offsets keep the natural order";
    const uint32_t real = std::min(live, n);
    for (const ops::RowOrder& order : gs.orders) {
      std::vector<uint32_t> want;
      for (uint32_t o : ref::conv_row_order(cpu_map, order.group))
        if (o < real) want.insert(want.end(), {ref::offset_mask(cpu_map, o, order.group), o});
      for (uint32_t o = real; o < n; ++o) want.insert(want.end(), {1u << order.group.count, o});
      EXPECT_EQ(order.pairs->download_as<uint32_t>(size_t(n) * 2), want) << "group " << order.group.first;
    }
    auto xb = test::upload_rows(ctx(), x);
    auto wb = test::upload_rows(ctx(), w.w), w3b = test::upload_rows(ctx(), w3.w), w1b = test::upload_rows(ctx(), w1.w);
    vk::Buffer b(ctx(), 64);
    b.upload(bias);
    const std::vector<uint32_t> poison(size_t(n) * 16, 0x7FC0BEEFu);
    const ops::ConvTerm terms[] = {
        {xb.get(), 16, &gs, wb.get()}, {xb.get(), 16, &gt, w3b.get()}, {xb.get(), 16, nullptr, w1b.get()}};
    auto full = std::make_unique<vk::Buffer>(ctx(), uint64_t(n) * 64),
         part = std::make_unique<vk::Buffer>(ctx(), uint64_t(n) * 64);
    part->upload(poison);
    vk::Sequence conv(ctx());
    const ops::Epilogue epi{&b, core::Activation::ReLU, 0.01f};
    ops::sparse_conv(conv, terms, n, 16, epi, *full);
    ops::sparse_conv(conv, terms, n, 16, epi, *part, {}, {}, sites->live());
    conv.run();
    const auto a = full->download_as<uint32_t>(size_t(n) * 16), c = part->download_as<uint32_t>(size_t(n) * 16);
    EXPECT_TRUE(std::equal(a.begin(), a.begin() + size_t(real) * 16, c.begin())) << "a live row changed";
    EXPECT_TRUE(std::equal(c.begin() + size_t(real) * 16, c.end(), poison.begin()))
        << "a row past the live count was written";
  }
}

// A 64 KiB binding limit splits the 27 x 32 x 32 weights into runs of offsets that cross the groups'
// boundary: the passes then cover each group's share of each run, and still change no bit.
TEST_F(ConvOrderTest, WeightRunsInsideGroupsUnderASmallBindingLimit) {
  static vk::Context capped({.validation = true, .max_storage_buffer_range = 64 << 10});
  const Grid g{32, 32, 8, 5};
  const auto cpu_sites = core::site_set_from_coords(test::surface_coords(g, 400, 11), g);
  ASSERT_LE(cpu_sites.size() * 32 * 4, size_t(64) << 10) << "the output must fit one binding to be ordered";
  auto sites = upload_sites(capped, cpu_sites);
  vk::Sequence seq(capped);
  const auto& gs = sites->submanifold(seq, {{3, 3, 3, 1}});
  seq.run();
  ASSERT_EQ(gs.orders.size(), 3u);  // groups 0-8, 9-17, 18-26; the weight runs 0-15 and 16-26 cross the second
  ASSERT_TRUE(ops::uses_row_orders(capped, gs, 32));
  expect_order_changes_no_bit(capped, test::random_rows(cpu_sites.size(), 32, 12), gs,
                              ref::submanifold_map(cpu_sites, {{3, 3, 3, 1}}), test::random_weights(27, 32, 32, 13),
                              "capped (3,3,3,1) 32 -> 32");
  EXPECT_EQ(capped.validation_errors(), 0u);
  EXPECT_EQ(capped.validation_warnings(), 0u);
}

}  // namespace
}  // namespace flow4d
