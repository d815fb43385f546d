// The CPU executor's AVX2 kernel (cpu/row_gemm.h) against a double-precision sum and its convs
// against the Eigen path, on shapes from no rows to thousands, every map kind and every channel count the
// model uses. Skipped, saying so, on a processor without AVX2 and FMA (the Eigen path is then the only one).
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <vector>

#include "flow4d/error.h"
#include "host_ref/kernel_map.h"
#include "cpu/conv.h"
#include "cpu/row_gemm.h"
#include "host_ref/sparse_conv.h"
#include "train/network_conv.h"
#include "tests/sparse_util.h"

namespace flow4d {
namespace {

#define SKIP_WITHOUT_AVX2() \
  if (!cpu::avx2_fma_available()) GTEST_SKIP() << "this processor has no AVX2 with FMA: only the Eigen path runs here"

std::vector<float> random_floats(size_t n, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<float> v(n);
  for (float& x : v) x = u(rng);
  return v;
}

// Every output within a rounding bound of the exact sum: (cin + 1) float roundings of at most the sum of
// the terms' magnitudes, twice over.
TEST(RowGemmTest, Avx2SumsAreExactUpToRounding) {
  SKIP_WITHOUT_AVX2();
  std::mt19937 rng(3);
  for (int cin : {1, 3, 16, 32, 64, 128, 384})
    for (int cout : {8, 16, 24, 32, 64, 128})
      for (size_t n : {size_t(0), size_t(1), size_t(5), size_t(6), size_t(7), size_t(13), size_t(200)}) {
        const size_t rows_in = n + 9;
        const std::vector<float> a = random_floats(rows_in * cin, rng), w = random_floats(size_t(cin) * cout, rng);
        std::vector<float> c = random_floats((n + 4) * cout, rng);
        const std::vector<float> c0 = c;
        // Gathered rows and the rows they add to, both in shuffled orders: pointers, not strides.
        std::vector<size_t> pick(rows_in), into(n + 4);
        std::iota(pick.begin(), pick.end(), 0);
        std::iota(into.begin(), into.end(), 0);
        std::shuffle(pick.begin(), pick.end(), rng);
        std::shuffle(into.begin(), into.end(), rng);
        std::vector<const float*> a_rows(n);
        std::vector<float*> c_rows(n);
        for (size_t r = 0; r < n; ++r) {
          a_rows[r] = a.data() + pick[r] * cin;
          c_rows[r] = c.data() + into[r] * cout;
        }
        cpu::row_gemm_avx2(a_rows.data(), c_rows.data(), n, w.data(), cin, cout);
        for (size_t r = 0; r < n; ++r)
          for (int j = 0; j < cout; ++j) {
            const size_t at = size_t(c_rows[r] - c.data()) + size_t(j);
            double exact = c0[at], magnitude = std::abs(c0[at]);
            for (int i = 0; i < cin; ++i) {
              exact += double(a_rows[r][i]) * w[size_t(i) * cout + j];
              magnitude += std::abs(double(a_rows[r][i]) * w[size_t(i) * cout + j]);
            }
            const double bound = 2.0 * (cin + 1) * std::ldexp(1.0, -24) * magnitude;
            ASSERT_LE(std::abs(c[at] - exact), bound)
                << "cin " << cin << " cout " << cout << " n " << n << " row " << r;
          }
        // Rows nobody names keep their values.
        std::vector<bool> named(n + 4, false);
        for (size_t r = 0; r < n; ++r) named[size_t(c_rows[r] - c.data()) / cout] = true;
        for (size_t row = 0; row < n + 4; ++row)
          if (!named[row]) {
            for (int j = 0; j < cout; ++j) ASSERT_EQ(c[row * cout + j], c0[row * cout + j]) << "untouched row " << row;
          }
      }
}

// A row's result is the same bits whichever rows share its call (the kernel's tiles of 6 rows and its
// remainders agree), so a conv's output does not depend on how its rows split into blocks.
TEST(RowGemmTest, Avx2RowsDoNotDependOnTheirNeighbours) {
  SKIP_WITHOUT_AVX2();
  std::mt19937 rng(5);
  const int cin = 40, cout = 24;
  const size_t n = 17;
  const std::vector<float> a = random_floats(n * cin, rng), w = random_floats(size_t(cin) * cout, rng);
  std::vector<float> together(n * cout, 0.5f), alone(n * cout, 0.5f);
  std::vector<const float*> a_rows(n);
  std::vector<float*> c_rows(n);
  for (size_t r = 0; r < n; ++r) a_rows[r] = a.data() + r * cin, c_rows[r] = together.data() + r * cout;
  cpu::row_gemm_avx2(a_rows.data(), c_rows.data(), n, w.data(), cin, cout);
  for (size_t r = 0; r < n; ++r) {
    float* c = alone.data() + r * cout;
    cpu::row_gemm_avx2(&a_rows[r], &c, 1, w.data(), cin, cout);
  }
  EXPECT_EQ(together, alone);
}

// Rows named more than once (inside one tile of 6 and across tiles) get every sum, in list order: the
// same bits as adding the pairs one call at a time.
TEST(RowGemmTest, Avx2RowNamedTwiceGetsBothSums) {
  SKIP_WITHOUT_AVX2();
  std::mt19937 rng(7);
  const int cin = 24, cout = 16;
  const std::vector<size_t> into = {0, 1, 0, 2, 3, 1, 4, 5, 6, 7, 8, 4, 2};
  const size_t n = into.size();
  const std::vector<float> a = random_floats(n * cin, rng), w = random_floats(size_t(cin) * cout, rng);
  std::vector<float> together = random_floats(9 * cout, rng), one_by_one = together;
  std::vector<const float*> a_rows(n);
  std::vector<float*> c_rows(n);
  for (size_t r = 0; r < n; ++r) a_rows[r] = a.data() + r * cin, c_rows[r] = together.data() + into[r] * cout;
  cpu::row_gemm_avx2(a_rows.data(), c_rows.data(), n, w.data(), cin, cout);
  for (size_t r = 0; r < n; ++r) {
    float* c = one_by_one.data() + into[r] * cout;
    cpu::row_gemm_avx2(&a_rows[r], &c, 1, w.data(), cin, cout);
  }
  EXPECT_EQ(together, one_by_one);
}

// The AVX2 epilogue is apply_epilogue's operations in its order: the same bits, for every combination of
// residual, bias and activation, on values that include -0, NaN and negative numbers.
TEST(RowGemmTest, Avx2EpilogueIsApplyEpilogueBitForBit) {
  SKIP_WITHOUT_AVX2();
  const Eigen::Index n = 37, cols = 24;
  core::RowMatrix y0 = test::random_rows(n, cols, 31, 4.0f);
  y0(0, 0) = -0.0f;
  y0(1, 3) = std::nanf("");
  y0(2, 5) = -1e30f;
  const core::RowMatrix residual = test::random_rows(n, cols, 32);
  std::mt19937 rng(33);
  const std::vector<float> bias = random_floats(size_t(cols), rng);
  for (int use = 0; use < 4; ++use)
    for (const core::Activation act : {core::Activation::None, core::Activation::ReLU, core::Activation::LeakyReLU}) {
      ref::Epilogue epi;
      epi.residual = use & 1 ? &residual : nullptr;
      epi.bias = use & 2 ? bias.data() : nullptr;
      epi.act = act;
      epi.slope = 0.1f;
      core::RowMatrix want = y0, got = y0;
      ref::apply_epilogue(want, epi);
      std::vector<float*> rows;
      std::vector<const float*> res;
      for (Eigen::Index o = 0; o < n; ++o) rows.push_back(got.row(o).data()), res.push_back(residual.row(o).data());
      cpu::epilogue_rows_avx2(rows.data(), rows.size(), int(cols), epi.residual ? res.data() : nullptr, epi.bias,
                              int(act), epi.slope);
      EXPECT_TRUE(test::bitwise_equal(got, want))
          << "residual " << (use & 1) << " bias " << (use & 2) << " act " << int(act);
    }
}

// Convs through each map kind, at the model's channel counts (and one the AVX2 kernel leaves to Eigen,
// 12 outputs), with several terms and every epilogue part: the AVX2 path within 1e-5 of the Eigen path,
// relative to the output's scale.
TEST(RowGemmTest, Avx2ConvsMatchTheEigenPath) {
  SKIP_WITHOUT_AVX2();
  const core::Grid g{64, 64, 16, 5};
  const core::SiteSet sites = core::site_set_from_coords(test::surface_coords(g, 6000, 21), g);
  const core::KernelMap spatial = ref::submanifold_map(sites, {{3, 3, 3, 1}});
  const core::KernelMap temporal = ref::submanifold_map(sites, {{1, 1, 1, 3}});
  const ref::Downsample down = ref::downsample(sites, {{2, 2, 2, 1}});
  const core::KernelMap inverse = ref::inverse_map(down);
  const core::SiteSet empty_sites = core::site_set_from_coords({}, g);
  const core::KernelMap empty = ref::submanifold_map(empty_sites, {{3, 3, 3, 1}});
  const uint32_t n = uint32_t(sites.size()), n_down = uint32_t(down.out.size());
  struct Case {
    const core::KernelMap* map;
    uint32_t rows_in, cin, cout;
  };
  const Case cases[] = {{&spatial, n, 16, 16},  {&spatial, n, 16, 32},      {&spatial, n, 32, 32},
                        {&spatial, n, 64, 64},  {&temporal, n, 128, 64},    {&down.map, n, 16, 32},
                        {&down.map, n, 64, 64}, {&inverse, n_down, 32, 16}, {nullptr, n, 96, 32},
                        {&spatial, n, 32, 12},  {&empty, 0, 32, 32}};
  for (const Case& c : cases) {
    const uint32_t K = c.map ? c.map->K : 1;
    const core::RowMatrix x = test::random_rows(c.rows_in, c.cin, 7),
                          x2 = test::random_rows(c.map ? c.map->n_out : n, 16, 8);
    const core::ConvWeights w = test::random_weights(K, c.cin, c.cout, 9), w2 = test::random_weights(1, 16, c.cout, 10);
    const std::vector<float> bias(c.cout, 0.25f);
    const core::RowMatrix residual = test::random_rows(c.map ? c.map->n_out : n, c.cout, 11);
    const std::vector<ref::ConvTerm> terms = {{&x, c.map, &w}, {&x2, nullptr, &w2}};
    ref::Epilogue epi;
    epi.bias = bias.data();
    epi.act = core::Activation::LeakyReLU;
    epi.residual = &residual;
    const core::RowMatrix eigen = ref::sparse_conv(terms, epi);
    const core::RowMatrix avx2 = cpu::sparse_conv(terms, epi, cpu::CpuKernels::avx2);
    EXPECT_LE(test::relative_error(avx2, eigen), 1e-5) << "K " << K << " cin " << c.cin << " cout " << c.cout;
    EXPECT_EQ(avx2.rows(), eigen.rows());
  }
}

// Outputs do not depend on the thread count (one and two threads, bitwise): blocks of rows are
// independent on this path too.
// The AVX2 conv given each map's pair lists (cpu::map_pairs, as the CPU executor passes them) is the conv
// that finds the pairs in the table, bit for bit: every map kind, several blocks of output rows, one map
// with no rows; pair lists of another map are refused.
TEST(RowGemmTest, Avx2ConvFromPairListsIsTheTableWalk) {
  SKIP_WITHOUT_AVX2();
  const core::Grid g{64, 64, 16, 5};
  const core::SiteSet sites = core::site_set_from_coords(test::surface_coords(g, 6000, 31), g);
  const ref::Downsample down = ref::downsample(sites, {{2, 2, 2, 1}});
  const core::SiteSet empty_sites = core::site_set_from_coords({}, g);
  const core::KernelMap maps[] = {ref::submanifold_map(sites, {{3, 3, 3, 1}}),
                                  ref::submanifold_map(sites, {{1, 1, 1, 3}}), down.map, ref::inverse_map(down),
                                  ref::submanifold_map(empty_sites, {{3, 3, 3, 1}})};
  ASSERT_GT(maps[0].n_out, 2 * ref::kConvBlockRows) << "the test wants several blocks";
  for (const core::KernelMap& m : maps) {
    const cpu::MapPairs pairs = cpu::map_pairs(m);
    const uint32_t rows_in = &m == &maps[3] ? uint32_t(down.out.size()) : uint32_t(sites.size());
    const core::RowMatrix x = test::random_rows(m.n_out ? rows_in : 0, 32, 3);
    const core::ConvWeights w = test::random_weights(m.K, 32, 32, 4);
    const std::vector<float> bias(32, -0.5f);
    const ref::Epilogue epi{bias.data(), core::Activation::ReLU, 0.01f};
    const std::vector<ref::ConvTerm> table = {{&x, &m, &w}};
    const std::vector<const cpu::MapPairs*> listed = {&pairs};
    EXPECT_TRUE(test::bitwise_equal(cpu::sparse_conv(table, epi, cpu::CpuKernels::avx2, listed),
                                    cpu::sparse_conv(table, epi, cpu::CpuKernels::avx2)))
        << "K " << m.K << ", " << m.n_out << " rows";
  }
  const cpu::MapPairs other = cpu::map_pairs(maps[1]);
  const core::RowMatrix x = test::random_rows(sites.size(), 32, 3);
  const core::ConvWeights w = test::random_weights(maps[0].K, 32, 32, 4);
  const std::vector<ref::ConvTerm> terms = {{&x, &maps[0], &w}};
  const std::vector<const cpu::MapPairs*> wrong = {&other}, too_many = {nullptr, nullptr};
  EXPECT_THROW(cpu::sparse_conv(terms, {}, cpu::CpuKernels::avx2, wrong), Error) << "another map's pair lists";
  EXPECT_THROW(cpu::sparse_conv(terms, {}, cpu::CpuKernels::avx2, too_many), Error) << "more pair lists than terms";
}

TEST(RowGemmTest, Avx2ConvIsDeterministic) {
  SKIP_WITHOUT_AVX2();
  const core::Grid g{64, 64, 16, 5};
  const core::SiteSet sites = core::site_set_from_coords(test::surface_coords(g, 8000, 23), g);
  const core::KernelMap m = ref::submanifold_map(sites, {{3, 3, 3, 1}});
  const core::RowMatrix x = test::random_rows(sites.size(), 64, 1);
  const core::ConvWeights w = test::random_weights(m.K, 64, 32, 2);
  const std::vector<ref::ConvTerm> terms = {{&x, &m, &w}};
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const core::RowMatrix one = cpu::sparse_conv(terms, {}, cpu::CpuKernels::avx2);
  omp_set_num_threads(2);
  const core::RowMatrix two = cpu::sparse_conv(terms, {}, cpu::CpuKernels::avx2);
  omp_set_num_threads(threads);
  EXPECT_TRUE(test::bitwise_equal(one, two));
  EXPECT_TRUE(test::bitwise_equal(two, cpu::sparse_conv(terms, {}, cpu::CpuKernels::avx2)));
}

// The weight-gradient kernel against a double-precision sum, at remainders of its 6-channel tiles and
// its 128-row chunks.
TEST(RowGemmTest, Avx2OuterSumsAreExactUpToRounding) {
  SKIP_WITHOUT_AVX2();
  std::mt19937 rng(11);
  for (int cin : {1, 5, 6, 16, 40})
    for (int cout : {8, 16, 24})
      for (size_t n : {size_t(0), size_t(1), size_t(127), size_t(128), size_t(300)}) {
        const std::vector<float> a = random_floats(n * cin, rng), b = random_floats(n * cout, rng);
        std::vector<float> dw = random_floats(size_t(cin) * cout, rng);
        const std::vector<float> dw0 = dw;
        std::vector<const float*> a_rows(n), b_rows(n);
        for (size_t r = 0; r < n; ++r) a_rows[r] = a.data() + (n - 1 - r) * cin, b_rows[r] = b.data() + r * cout;
        cpu::outer_sum_avx2(a_rows.data(), b_rows.data(), n, dw.data(), cin, cout);
        for (int i = 0; i < cin; ++i)
          for (int j = 0; j < cout; ++j) {
            double exact = dw0[size_t(i) * cout + j], magnitude = std::abs(exact);
            for (size_t r = 0; r < n; ++r) {
              exact += double(a_rows[r][i]) * b_rows[r][j];
              magnitude += std::abs(double(a_rows[r][i]) * b_rows[r][j]);
            }
            ASSERT_LE(std::abs(dw[size_t(i) * cout + j] - exact), 2.0 * (n + 1) * std::ldexp(1.0, -24) * magnitude)
                << "cin " << cin << " cout " << cout << " n " << n;
          }
      }
}

// The training convs (network_conv) in float through the AVX2 kernels against the same convs in double
// (the Eigen path): forward, input gradients and weight gradients within 1e-5 of the output's scale, for
// every map kind, several inputs, and widths the kernels leave to Eigen (12).
TEST(RowGemmTest, Avx2TrainingConvsMatchDoublePrecision) {
  SKIP_WITHOUT_AVX2();
  using train::Rows;
  const core::Grid g{48, 48, 16, 5};
  const core::SiteSet sites = core::site_set_from_coords(test::surface_coords(g, 4000, 41), g);
  const core::KernelMap spatial = ref::submanifold_map(sites, {{3, 3, 3, 1}});
  const ref::Downsample down = ref::downsample(sites, {{2, 2, 2, 1}});
  const core::KernelMap inverse = ref::inverse_map(down);
  const Eigen::Index n = Eigen::Index(sites.size()), n_down = Eigen::Index(down.out.size());
  struct Case {
    const core::KernelMap* map;
    Eigen::Index rows_in;
    std::vector<Eigen::Index> widths;
    Eigen::Index cout;
  };
  const Case cases[] = {{&spatial, n, {16, 32}, 16},    {&down.map, n, {32}, 64},    {&inverse, n_down, {64}, 32},
                        {nullptr, n, {16, 16, 32}, 16}, {&spatial, n, {16, 12}, 16}, {&spatial, n, {16}, 12}};
  for (const Case& c : cases) {
    std::vector<Rows<double>> xd;
    Eigen::Index cin = 0;
    for (size_t j = 0; j < c.widths.size(); ++j) {
      xd.push_back(test::random_rows(c.rows_in, c.widths[j], 50 + uint32_t(j)).cast<double>());
      cin += c.widths[j];
    }
    const Eigen::Index K = c.map ? Eigen::Index(c.map->K) : 1, n_out = c.map ? Eigen::Index(c.map->n_out) : c.rows_in;
    const Rows<double> wd = test::random_rows(K * cin, c.cout, 60).cast<double>();
    const Rows<double> dyd = test::random_rows(n_out, c.cout, 61).cast<double>();
    std::vector<Rows<float>> xf;
    for (const Rows<double>& x : xd) xf.push_back(x.cast<float>());
    std::vector<const Rows<double>*> pd;
    std::vector<const Rows<float>*> pf;
    for (size_t j = 0; j < xd.size(); ++j) pd.push_back(&xd[j]), pf.push_back(&xf[j]);
    const Rows<float> wf = wd.cast<float>(), dyf = dyd.cast<float>();
    const std::string what = "K " + std::to_string(K) + " cout " + std::to_string(c.cout);
    const Rows<double> yd = train::conv_multi_forward(pd, c.map, wd);
    EXPECT_LE(test::relative_error(train::conv_multi_forward(pf, c.map, wf), yd.cast<float>()), 1e-5) << what;
    const auto gd = train::conv_multi_backward(pd, c.map, wd, dyd);
    const auto gf = train::conv_multi_backward(pf, c.map, wf, dyf);
    EXPECT_LE(test::relative_error(gf.dw, gd.dw.cast<float>()), 1e-5) << what << " dw";
    for (size_t j = 0; j < xd.size(); ++j)
      EXPECT_LE(test::relative_error(gf.dx[j], gd.dx[j].cast<float>()), 1e-5) << what << " dx " << j;
  }
}

}  // namespace
}  // namespace flow4d
