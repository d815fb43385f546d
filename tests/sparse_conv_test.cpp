// Sparse convolution and row ops. A dense brute-force evaluation written here, from the checkpoint's own
// weight layout [out, k0, k1, k2, k3, in], pins the semantics (cross-correlation, offset order, pooling
// floor/mod, inverse mapping); the CPU reference must equal it, and the GPU the CPU, at every Flow4D shape.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "flow4d/error.h"
#include "host_ref/kernel_map.h"
#include "host_ref/sparse_conv.h"
#include "ops/rows.h"
#include "ops/sparse_conv.h"
#include "sparse/site_set.h"
#include "tests/bitwise.h"
#include "tests/gpu_test.h"
#include "tests/sparse_util.h"

namespace flow4d {
namespace {

using core::Coord;
using core::Grid;
using core::KernelShape;
using core::RowMatrix;

constexpr double kTolerance = 1e-5;  // max abs error relative to the output scale

// Weights as the checkpoint stores them: W[co][r0][r1][r2][r3][ci] row-major.
struct StoredWeights {
  KernelShape shape;
  uint32_t cin, cout;
  std::vector<float> w;
  float at(uint32_t co, const Coord& r, uint32_t ci) const {
    const size_t k = ((size_t(r.x) * shape.k[1] + r.y) * shape.k[2] + r.z) * shape.k[3] + r.t;
    return w[(size_t(co) * shape.volume() + k) * cin + ci];
  }
  // The engine's layout: offset k's (cin x cout) block, k row-major over the kernel dims.
  core::ConvWeights engine() const {
    core::ConvWeights out(uint32_t(shape.volume()), cin, cout);
    for (int k = 0; k < shape.volume(); ++k)
      for (uint32_t ci = 0; ci < cin; ++ci)
        for (uint32_t co = 0; co < cout; ++co) out.w(k * cin + ci, co) = at(co, core::offset_of(k, shape), ci);
    return out;
  }
};

StoredWeights stored_weights(const KernelShape& shape, uint32_t cin, uint32_t cout, uint32_t seed) {
  StoredWeights s{shape, cin, cout, {}};
  const RowMatrix r = test::random_rows(size_t(cout) * shape.volume() * cin, 1, seed, 0.5f);
  s.w.assign(r.data(), r.data() + r.size());
  return s;
}

// Dense evaluation on the grid: every cell holds the features of its site or zeros.
struct Dense {
  Grid g;
  uint32_t c;
  std::vector<double> v;
  Dense(const core::SiteSet& s, const RowMatrix& x) : g(s.grid), c(uint32_t(x.cols())), v(g.volume() * c, 0.0) {
    for (size_t i = 0; i < s.size(); ++i)
      for (uint32_t ch = 0; ch < c; ++ch) v[size_t(s.keys[i]) * c + ch] = x(i, ch);
  }
  double at(const Coord& p, uint32_t ch) const { return g.contains(p) ? v[size_t(core::key_of(p, g)) * c + ch] : 0.0; }
};

// y(o) = sum_r W[:, r, :] . x(o * stride - pad + r), at the given output sites.
RowMatrix dense_conv(const Dense& x, const core::SiteSet& out, const StoredWeights& w, const Coord& stride,
                     const Coord& pad) {
  RowMatrix y = RowMatrix::Zero(out.size(), w.cout);
  for (size_t o = 0; o < out.size(); ++o) {
    const Coord oc = out.coord(o);
    for (uint32_t co = 0; co < w.cout; ++co) {
      double acc = 0;
      for (int k = 0; k < w.shape.volume(); ++k) {
        const Coord r = core::offset_of(k, w.shape);
        const Coord in{oc.x * stride.x - pad.x + r.x, oc.y * stride.y - pad.y + r.y, oc.z * stride.z - pad.z + r.z,
                       oc.t * stride.t - pad.t + r.t};
        for (uint32_t ci = 0; ci < w.cin; ++ci) acc += double(w.at(co, r, ci)) * x.at(in, ci);
      }
      y(o, co) = float(acc);
    }
  }
  return y;
}

// The measure every GPU-vs-CPU float check uses: scaled by the output, and a NaN (what a never-written,
// poisoned output holds) or a shape mismatch can never pass.
TEST(SparseConvRefTest, RelativeErrorScalesAndRejectsNaN) {
  core::RowMatrix want(2, 2), got(2, 2);
  want << 10, -20, 0.5f, 0;
  got << 10, -19, 0.5f, 0;
  EXPECT_DOUBLE_EQ(ref::relative_error(got, want), 1.0 / 20.0);
  EXPECT_NEAR(ref::relative_error(want * 1e-3f, want * 0), 0.02, 1e-6) << "scale at least 1";
  got(1, 1) = NAN;
  EXPECT_EQ(ref::relative_error(got, want), INFINITY);
  EXPECT_EQ(ref::relative_error(want, got), INFINITY);
  EXPECT_EQ(ref::relative_error(core::RowMatrix(2, 3), want), INFINITY);
  EXPECT_EQ(ref::relative_error(core::RowMatrix(0, 16), core::RowMatrix(0, 16)), 0.0);
}

TEST(SparseConvRefTest, SubmanifoldConvIsCrossCorrelation) {
  const Grid g{7, 6, 5, 3};
  const auto sites = core::site_set_from_coords(test::random_coords(g, 120, 1), g);
  const RowMatrix x = test::random_rows(sites.size(), 5, 2);
  for (const KernelShape k : {KernelShape{{3, 3, 3, 1}}, KernelShape{{1, 1, 1, 3}}, KernelShape{{3, 3, 3, 3}}}) {
    const StoredWeights w = stored_weights(k, 5, 4, 3);
    const RowMatrix expect =
        dense_conv(Dense(sites, x), sites, w, {1, 1, 1, 1}, {k.k[0] / 2, k.k[1] / 2, k.k[2] / 2, k.k[3] / 2});
    const auto map = ref::submanifold_map(sites, k);
    const auto ew = w.engine();
    const ref::ConvTerm term{&x, &map, &ew};
    EXPECT_LE(test::relative_error(ref::sparse_conv({&term, 1}), expect), 1e-6) << k.str();
  }
}

TEST(SparseConvRefTest, PoolingAndInverseConv) {
  const Grid g{8, 8, 4, 3};
  const auto sites = core::site_set_from_coords(test::random_coords(g, 100, 4), g);
  const RowMatrix x = test::random_rows(sites.size(), 6, 5);
  for (const KernelShape s : {KernelShape{{2, 2, 2, 1}}, KernelShape{{2, 2, 1, 1}}}) {
    const auto d = ref::downsample(sites, s);
    const StoredWeights w = stored_weights(s, 6, 3, 6);
    const auto ew = w.engine();
    const RowMatrix expect = dense_conv(Dense(sites, x), d.out, w, {s.k[0], s.k[1], s.k[2], s.k[3]}, {0, 0, 0, 0});
    const ref::ConvTerm down{&x, &d.map, &ew};
    const RowMatrix pooled = ref::sparse_conv({&down, 1});
    EXPECT_LE(test::relative_error(pooled, expect), 1e-6) << s.str();

    // Inverse: out[i] = W_inv[:, r(i), :] . pooled[parent(i)] on the pooling's input sites.
    const StoredWeights wi = stored_weights(s, 3, 6, 7);
    const auto ewi = wi.engine();
    const auto inv = ref::inverse_map(d);
    const ref::ConvTerm up{&pooled, &inv, &ewi};
    const RowMatrix restored = ref::sparse_conv({&up, 1});
    ASSERT_EQ(size_t(restored.rows()), sites.size());
    for (size_t i = 0; i < sites.size(); ++i) {
      const Coord c = sites.coord(i);
      const Coord r{c.x % s.k[0], c.y % s.k[1], c.z % s.k[2], c.t % s.k[3]};
      for (uint32_t co = 0; co < 6; ++co) {
        double acc = 0;
        for (uint32_t ci = 0; ci < 3; ++ci) acc += double(wi.at(co, r, ci)) * pooled(d.parent[i], ci);
        EXPECT_NEAR(restored(i, co), acc, 1e-5);
      }
    }
  }
}

TEST(SparseConvRefTest, ConvOverAConcatenationIsASumOfConvs) {
  const Grid g{16, 16, 4, 3};
  const auto sites = core::site_set_from_coords(test::random_coords(g, 300, 8), g);
  const auto map = ref::submanifold_map(sites, {{3, 3, 3, 1}});
  const RowMatrix a = test::random_rows(sites.size(), 8, 9), b = test::random_rows(sites.size(), 4, 10);
  const auto wa = test::random_weights(27, 8, 16, 11), wb = test::random_weights(27, 4, 16, 12);
  core::ConvWeights wab(27, 12, 16);  // the concatenation's weights: W[k] rows [a-rows; b-rows]
  for (uint32_t k = 0; k < 27; ++k) {
    wab.w.middleRows(k * 12, 8) = wa.w.middleRows(k * 8, 8);
    wab.w.middleRows(k * 12 + 8, 4) = wb.w.middleRows(k * 4, 4);
  }
  const RowMatrix ab = ref::concat_rows(a, b);
  const ref::ConvTerm whole{&ab, &map, &wab};
  const ref::ConvTerm parts[2] = {{&a, &map, &wa}, {&b, &map, &wb}};
  EXPECT_LE(test::relative_error(ref::sparse_conv(parts), ref::sparse_conv({&whole, 1})), 1e-6);
}

class SparseConvTest : public test::GpuTest {
 protected:
  std::unique_ptr<sparse::SiteSet> upload_sites(const core::SiteSet& s) {
    auto keys = std::shared_ptr<vk::Buffer>(test::upload_vector(ctx(), s.keys));
    return std::make_unique<sparse::SiteSet>(s.grid, uint32_t(s.size()), keys);
  }

  // Runs a (multi-term) conv on the GPU and on the CPU with the same maps, returns both.
  std::pair<RowMatrix, RowMatrix> both(const std::vector<RowMatrix>& xs,
                                       const std::vector<const core::KernelMap*>& maps,
                                       const std::vector<const ops::DeviceKernelMap*>& gmaps,
                                       const std::vector<core::ConvWeights>& ws, uint32_t n_out,
                                       const ref::Epilogue& epi) {
    std::vector<ref::ConvTerm> terms;
    for (size_t j = 0; j < xs.size(); ++j) terms.push_back({&xs[j], maps[j], &ws[j]});
    const RowMatrix cpu = ref::sparse_conv(terms, epi);
    std::vector<std::unique_ptr<vk::Buffer>> xb, wb;
    std::vector<ops::ConvTerm> gterms;
    for (size_t j = 0; j < xs.size(); ++j) {
      xb.push_back(test::upload_rows(ctx(), xs[j]));
      wb.push_back(test::upload_rows(ctx(), ws[j].w));
      gterms.push_back({xb.back().get(), ws[j].cin, gmaps[j], wb.back().get()});
    }
    const uint32_t cout = ws[0].cout;
    std::unique_ptr<vk::Buffer> bias;
    if (epi.bias) {
      bias = std::make_unique<vk::Buffer>(ctx(), cout * 4);
      bias->upload(epi.bias, cout * 4);
    }
    vk::Buffer y(ctx(), uint64_t(n_out) * cout * 4);
    vk::Sequence seq(ctx());
    ops::sparse_conv(seq, gterms, n_out, cout, {bias.get(), epi.act, epi.slope}, y);
    seq.run();
    return {test::download_rows(y, n_out, cout), cpu};
  }
};

// Every (Cin, Cout) a Flow4D block uses per term, and the concatenation widths 48, 96, 192 as single terms.
TEST_F(SparseConvTest, SubmanifoldConvAtFlow4DShapes) {
  const Grid g{96, 96, 16, 5};
  const auto cpu_sites = core::site_set_from_coords(test::surface_coords(g, 6000, 13), g);
  auto sites = upload_sites(cpu_sites);
  vk::Sequence seq(ctx());
  const KernelShape spatial{{3, 3, 3, 1}}, temporal{{1, 1, 1, 3}};
  const auto& gs = sites->submanifold(seq, spatial);
  const auto& gt = sites->submanifold(seq, temporal);
  seq.run();
  const auto ms = ref::submanifold_map(cpu_sites, spatial), mt = ref::submanifold_map(cpu_sites, temporal);
  const uint32_t n = uint32_t(cpu_sites.size());
  const std::vector<float> bias(128, 0.1f);
  const std::pair<uint32_t, uint32_t> shapes[] = {{16, 16},  {16, 32}, {32, 32}, {32, 64},  {64, 64}, {128, 128},
                                                  {128, 64}, {48, 16}, {96, 32}, {192, 64}, {64, 16}};
  uint32_t seed = 100;
  for (auto [cin, cout] : shapes) {
    for (int which = 0; which < 2; ++which) {
      const bool sp = which == 0;
      const std::vector<RowMatrix> xs = {test::random_rows(n, cin, seed++)};
      const std::vector<core::ConvWeights> ws = {test::random_weights(sp ? 27 : 3, cin, cout, seed++)};
      const ref::Epilogue epi{bias.data(), core::Activation::LeakyReLU, 0.01f};
      auto [gpu, cpu] = both(xs, {sp ? &ms : &mt}, {sp ? &gs : &gt}, ws, n, epi);
      EXPECT_LE(test::relative_error(gpu, cpu), kTolerance) << cin << " -> " << cout << (sp ? " spatial" : " temporal");
    }
  }
}

TEST_F(SparseConvTest, FusionConvOverThreeInputsWithEveryEpilogue) {
  const uint32_t n = 2000, m = 32, in = 16;
  const std::vector<RowMatrix> xs = {test::random_rows(n, m, 1), test::random_rows(n, m, 2),
                                     test::random_rows(n, in, 3)};
  const std::vector<core::ConvWeights> ws = {test::random_weights(1, m, m, 4), test::random_weights(1, m, m, 5),
                                             test::random_weights(1, in, m, 6)};
  const RowMatrix bias_row = test::random_rows(1, m, 7);
  const std::vector<float> bias(bias_row.data(), bias_row.data() + m);
  for (const ref::Epilogue epi :
       {ref::Epilogue{}, ref::Epilogue{bias.data()}, ref::Epilogue{bias.data(), core::Activation::ReLU},
        ref::Epilogue{bias.data(), core::Activation::LeakyReLU, 0.2f},
        ref::Epilogue{nullptr, core::Activation::ReLU}}) {
    auto [gpu, cpu] = both(xs, {nullptr, nullptr, nullptr}, {nullptr, nullptr, nullptr}, ws, n, epi);
    EXPECT_LE(test::relative_error(gpu, cpu), kTolerance) << "activation " << int(epi.act);
    if (epi.act == core::Activation::ReLU) {
      EXPECT_GE(gpu.minCoeff(), 0.0f);
    }
  }
}

// A 1x1 conv over 2 to 4 inputs runs as one dispatch (shaders/sparse_conv_terms.comp); term by term
// (FLOW4D_CONV_TERMS=passes) it is the same sums in the same order, so the outputs must agree bit for bit,
// in the row-lanes and the classic layouts, from no rows to many, with rows past a live count untouched.
TEST_F(SparseConvTest, FusedTermsAreThePassesBitForBit) {
  struct Case {
    uint32_t n;
    std::vector<uint32_t> cins;
    uint32_t cout;
  };
  const std::vector<Case> cases = {{0, {16, 16}, 16},        {1, {32, 32, 16}, 32},        {777, {16, 16, 16}, 16},
                                   {5000, {64, 64, 64}, 64}, {3000, {32, 32, 64, 64}, 32}, {40000, {64, 128}, 128}};
  const RowMatrix bias_row = test::random_rows(1, 128, 3);
  vk::Buffer bias(ctx(), 128 * 4);
  bias.upload(bias_row.data(), 128 * 4);
  uint32_t seed = 40;
  for (const ops::ConvVariant variant : {ops::default_conv_variant(ctx()), ops::conv_variant_from_name("r16w32o")}) {
    for (const Case& c : cases) {
      std::vector<std::unique_ptr<vk::Buffer>> buffers;
      std::vector<ops::ConvTerm> terms;
      for (uint32_t cin : c.cins) {
        buffers.push_back(test::upload_rows(ctx(), test::random_rows(std::max(c.n, 1u), cin, seed++)));
        vk::Buffer* x = buffers.back().get();
        buffers.push_back(test::upload_rows(ctx(), test::random_rows(cin, c.cout, seed++)));
        terms.push_back({x, cin, nullptr, buffers.back().get()});
      }
      ops::LiveRows live;  // the last case: only the first 30000 rows are live
      if (c.n == 40000) {
        live.counts = std::make_shared<vk::Buffer>(ctx(), 4);
        const uint32_t count = 30000;
        live.counts->upload(&count, 4);
      }
      auto run = [&](const char* mode) {
        test::RuntimeSwitch chosen(ctx(), [&](core::RuntimeOptions& o) { o.conv_terms = mode; });
        vk::Buffer y(ctx(), uint64_t(std::max(c.n, 1u)) * c.cout * 4);
        vk::Sequence seq(ctx());
        seq.fill(y, 0x7FC00000u);  // NaN: rows the conv must not write stay NaN
        ops::sparse_conv(seq, terms, c.n, c.cout, {&bias, core::Activation::LeakyReLU, 0.1f}, y, variant, {}, live);
        seq.run();
        return y.download_as<float>(size_t(c.n) * c.cout);
      };
      const std::vector<float> passes = run("passes"), fused = run("fused");
      SCOPED_TRACE(variant.name() + ", " + std::to_string(c.cins.size()) + " terms, " + std::to_string(c.n) + " rows");
      ASSERT_EQ(passes.size(), fused.size());
      EXPECT_TRUE(test::bitwise_equal(passes, fused));
      if (live) {
        EXPECT_TRUE(std::isnan(fused.back())) << "a row past the live count was written";
        EXPECT_FALSE(std::isnan(fused.front()));
      }
    }
  }
  test::RuntimeSwitch sometimes(ctx(), [](core::RuntimeOptions& o) { o.conv_terms = "sometimes"; });
  vk::Buffer y(ctx(), 64 * 16 * 4);
  vk::Sequence seq(ctx());
  auto x = test::upload_rows(ctx(), test::random_rows(64, 16, 1)),
       w = test::upload_rows(ctx(), test::random_rows(16, 16, 2));
  const ops::ConvTerm two[2] = {{x.get(), 16, nullptr, w.get()}, {x.get(), 16, nullptr, w.get()}};
  EXPECT_THROW(ops::sparse_conv(seq, two, 64, 16, {}, y), Error);
}

TEST_F(SparseConvTest, PoolingAndInverseConvThroughTheSameMachinery) {
  const Grid g{128, 128, 16, 5};
  const auto cpu_sites = core::site_set_from_coords(test::surface_coords(g, 8000, 20), g);
  auto sites = upload_sites(cpu_sites);
  for (const KernelShape s : {KernelShape{{2, 2, 2, 1}}, KernelShape{{2, 2, 1, 1}}}) {
    vk::Sequence seq(ctx());
    const auto& gd = sites->downsample(seq, s);
    const auto& ginv = sites->inverse(seq, s);
    seq.run();
    const auto d = ref::downsample(cpu_sites, s);
    const auto inv = ref::inverse_map(d);
    const uint32_t K = uint32_t(s.volume());
    const std::vector<RowMatrix> x = {test::random_rows(cpu_sites.size(), 32, 21)};
    auto [pooled_gpu, pooled_cpu] =
        both(x, {&d.map}, {&gd.map}, {test::random_weights(K, 32, 64, 22)}, d.out.size(), {});
    EXPECT_LE(test::relative_error(pooled_gpu, pooled_cpu), kTolerance) << "pool " << s.str();
    auto [up_gpu, up_cpu] =
        both({pooled_cpu}, {&inv}, {&ginv}, {test::random_weights(K, 64, 32, 23)}, uint32_t(cpu_sites.size()), {});
    EXPECT_LE(test::relative_error(up_gpu, up_cpu), kTolerance) << "inverse " << s.str();
  }
}

TEST_F(SparseConvTest, EmptyAndSingleSite) {
  for (size_t count : {size_t(0), size_t(1)}) {
    const Grid g{8, 8, 8, 2};
    const auto cpu_sites = core::site_set_from_coords(test::random_coords(g, count, 30), g);
    auto sites = upload_sites(cpu_sites);
    vk::Sequence seq(ctx());
    const auto& gm = sites->submanifold(seq, {{3, 3, 3, 1}});
    seq.run();
    const auto m = ref::submanifold_map(cpu_sites, {{3, 3, 3, 1}});
    auto [gpu, cpu] = both({test::random_rows(count, 16, 31)}, {&m}, {&gm}, {test::random_weights(27, 16, 16, 32)},
                           uint32_t(count), {});
    EXPECT_LE(test::relative_error(gpu, cpu), kTolerance);
    EXPECT_EQ(gpu.rows(), Eigen::Index(count));
  }
}

// The upper end of the site counts: 400 k sites at 64 channels is ~100 MiB per tensor, just inside
// lavapipe's 128 MiB binding limit; a temporal map keeps the test quick.
TEST_F(SparseConvTest, FourHundredThousandSites) {
  const Grid g{512, 512, 32, 5};
  const auto cpu_sites = core::site_set_from_coords(test::random_coords(g, 400000, 60), g);
  auto sites = upload_sites(cpu_sites);
  vk::Sequence seq(ctx());
  const auto& gm = sites->submanifold(seq, {{1, 1, 1, 3}});
  seq.run();
  const auto m = ref::submanifold_map(cpu_sites, {{1, 1, 1, 3}});
  EXPECT_EQ(gm.table->download_as<int32_t>(m.table.size()), m.table);
  auto [gpu, cpu] =
      both({test::random_rows(400000, 64, 61)}, {&m}, {&gm}, {test::random_weights(3, 64, 64, 62)}, 400000, {});
  EXPECT_LE(test::relative_error(gpu, cpu), kTolerance);
}

TEST_F(SparseConvTest, DeterministicRunToRun) {
  const Grid g{64, 64, 8, 5};
  const auto cpu_sites = core::site_set_from_coords(test::surface_coords(g, 5000, 40), g);
  auto sites = upload_sites(cpu_sites);
  vk::Sequence seq(ctx());
  const auto& gm = sites->submanifold(seq, {{3, 3, 3, 1}});
  seq.run();
  const auto m = ref::submanifold_map(cpu_sites, {{3, 3, 3, 1}});
  const std::vector<RowMatrix> x = {test::random_rows(cpu_sites.size(), 64, 41)};
  const std::vector<core::ConvWeights> w = {test::random_weights(27, 64, 64, 42)};
  auto first = both(x, {&m}, {&gm}, w, uint32_t(cpu_sites.size()), {});
  auto second = both(x, {&m}, {&gm}, w, uint32_t(cpu_sites.size()), {});
  EXPECT_TRUE(test::bitwise_equal(first.first, second.first)) << "GPU";
  EXPECT_TRUE(test::bitwise_equal(first.second, second.second)) << "CPU";
}

TEST_F(SparseConvTest, BadShapesAreRefused) {
  vk::Buffer x(ctx(), 64 * 16 * 4), w(ctx(), 16 * 12 * 4), y(ctx(), 64 * 12 * 4);
  vk::Sequence seq(ctx());
  const ops::ConvTerm t{&x, 16, nullptr, &w};
  EXPECT_THROW(ops::sparse_conv(seq, {&t, 1}, 64, 12, {}, y), Error) << "Cout not a multiple of 8";
  vk::Buffer small(ctx(), 16);
  const ops::ConvTerm t2{&x, 16, nullptr, &small};
  EXPECT_THROW(ops::sparse_conv(seq, {&t2, 1}, 64, 16, {}, y), Error) << "weights too small";
  EXPECT_THROW(ops::sparse_conv(seq, {}, 64, 16, {}, y), Error);
}

class RowsTest : public test::GpuTest {};

TEST_F(RowsTest, LinearGatherConcatMatchTheReference) {
  const std::tuple<uint32_t, uint32_t, core::Activation> shapes[] = {
      {9, 16, core::Activation::ReLU}, {32, 32, core::Activation::ReLU}, {32, 3, core::Activation::None}};
  for (uint32_t n : {0u, 1u, 5000u}) {
    for (auto [cin, cout, act] : shapes) {
      const RowMatrix x = test::random_rows(n, cin, n + cin), w = test::random_rows(cin, cout, cout);
      const RowMatrix b = test::random_rows(1, cout, 3);
      const ref::Epilogue epi{b.data(), act};
      const RowMatrix cpu = ref::linear_rows(x, w, epi);
      auto xb = test::upload_rows(ctx(), x), wb = test::upload_rows(ctx(), w), bb = test::upload_rows(ctx(), b);
      vk::Buffer y(ctx(), uint64_t(n) * cout * 4);
      vk::Sequence seq(ctx());
      ops::linear_rows(seq, *xb, n, cin, *wb, cout, {bb.get(), act}, y);
      seq.run();
      EXPECT_LE(test::relative_error(test::download_rows(y, n, cout), cpu), kTolerance) << cin << " -> " << cout;
    }
    const RowMatrix x = test::random_rows(n, 16, 50), extra = test::random_rows(n, 16, 51);
    std::vector<int32_t> index(n);
    for (uint32_t i = 0; i < n; ++i) index[i] = (i % 7 == 3) ? -1 : int32_t((i * 31) % n);
    auto xb = test::upload_rows(ctx(), x), eb = test::upload_rows(ctx(), extra);
    auto ib = test::upload_vector(ctx(), index);
    vk::Buffer g(ctx(), uint64_t(n) * 16 * 4), c(ctx(), uint64_t(n) * 32 * 4);
    vk::Sequence seq(ctx());
    ops::gather_rows(seq, *xb, 16, *ib, n, g);
    ops::concat_rows(seq, g, 16, *eb, 16, n, c);
    seq.run();
    const RowMatrix gathered = ref::gather_rows(x, index);
    EXPECT_TRUE(test::bitwise_equal(test::download_rows(g, n, 16), gathered));
    EXPECT_TRUE(test::bitwise_equal(test::download_rows(c, n, 32), ref::concat_rows(gathered, extra)));
  }
}

}  // namespace
}  // namespace flow4d
