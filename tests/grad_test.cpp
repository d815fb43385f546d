// The training definitions (train/) against central finite differences in double precision:
// for each op, L = sum(R .* y) with R random, so dL/dy = R, and every analytic gradient must equal the
// numeric one. Also: the training conv forward equals the inference conv, scatter_mean equals
// segment_mean, and the BatchNorm fold equals what the graph builder folds.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "flow4d/error.h"
#include "host_ref/kernel_map.h"
#include "host_ref/sparse_conv.h"
#include "train/batch_norm.h"
#include "train/grad_ops.h"
#include "train/point_layers.h"
#include "host_ref/voxelize.h"
#include "model/graph.h"
#include "tests/finite_difference.h"

namespace flow4d {
namespace {

namespace tr = train;
using Index = Eigen::Index;
using test::kGradTolerance;
using test::kStep;
using test::Rd;
using Vd = tr::RowVec<double>;
// The training conv and the inference conv sum in different orders (and the latter contracts to FMA).
constexpr double kConvTolerance = 1e-5;

template <class M>
M random_like(Index rows, Index cols, uint32_t seed, double scale = 1.0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-scale, scale);
  M m(rows, cols);
  for (Index i = 0; i < m.size(); ++i) m.data()[i] = typename M::Scalar(u(rng));
  return m;
}
Rd rnd(Index rows, Index cols, uint32_t seed, double scale = 1.0) { return random_like<Rd>(rows, cols, seed, scale); }
Vd rnd_vec(Index cols, uint32_t seed, double scale = 1.0) { return random_like<Vd>(1, cols, seed, scale); }

double dot(const Rd& r, const Rd& y) { return (r.array() * y.array()).sum(); }

// dL/dp by central differences, p restored afterwards.
template <class M, class F>
M numeric_gradient(M& p, F&& loss) {
  M g(p.rows(), p.cols());
  for (Index i = 0; i < p.size(); ++i) {
    const double keep = p.data()[i];
    p.data()[i] = keep + kStep;
    const double up = loss();
    p.data()[i] = keep - kStep;
    const double down = loss();
    p.data()[i] = keep;
    g.data()[i] = (up - down) / (2 * kStep);
  }
  return g;
}

template <class M, class F>
void expect_gradient(const M& analytic, M& param, F&& loss, const char* what) {
  const M numeric = numeric_gradient(param, loss);
  ASSERT_EQ(analytic.rows(), numeric.rows()) << what;
  ASSERT_EQ(analytic.cols(), numeric.cols()) << what;
  double worst = 0, scale = 1;
  for (Index i = 0; i < numeric.size(); ++i) {
    worst = std::max(worst, std::abs(double(analytic.data()[i]) - numeric.data()[i]));
    scale = std::max(scale, std::abs(double(numeric.data()[i])));
  }
  EXPECT_LE(worst / scale, kGradTolerance) << what;
}

// About n distinct random sites of `grid` (duplicates collapse).
core::SiteSet random_sites(const core::Grid& g, size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<core::Coord> c;
  for (size_t i = 0; i < n; ++i)
    c.push_back({int32_t(rng() % g.x), int32_t(rng() % g.y), int32_t(rng() % g.z), int32_t(rng() % g.t)});
  return core::site_set_from_coords(c, g);
}

const core::Grid kGrid{4, 4, 4, 3};
const core::KernelShape kSpatial{{3, 3, 3, 1}}, kTemporal{{1, 1, 1, 3}}, kPool{{2, 2, 2, 1}};

// One conv term's gradients against finite differences.
void check_conv(const Rd& x0, const core::KernelMap* map, const Rd& w0, uint32_t seed) {
  Rd x = x0, w = w0;
  const Index n_out = map ? Index(map->n_out) : x.rows();
  const Rd R = rnd(n_out, w.cols(), seed);
  const auto loss = [&] { return dot(R, tr::conv_forward(x, map, w)); };
  const tr::ConvGrad<double> g = tr::conv_backward(x, map, w, R);
  expect_gradient(g.dx, x, loss, "conv dx");
  expect_gradient(g.dw, w, loss, "conv dw");
}

TEST(GradConv, SubmanifoldSpatialAndTemporal) {
  const core::SiteSet s = random_sites(kGrid, 30, 1);
  for (const core::KernelShape& k : {kSpatial, kTemporal}) {
    SCOPED_TRACE(k.str());
    const core::KernelMap m = ref::submanifold_map(s, k);
    check_conv(rnd(Index(s.size()), 3, 2), &m, rnd(m.K * 3, 4, 3, 0.3), 4);
  }
}

TEST(GradConv, PoolingAndInverse) {
  const core::SiteSet s = random_sites(kGrid, 30, 5);
  const ref::Downsample d = ref::downsample(s, kPool);
  const core::KernelMap inv = ref::inverse_map(d);
  check_conv(rnd(Index(s.size()), 3, 6), &d.map, rnd(8 * 3, 4, 7, 0.5), 8);
  check_conv(rnd(Index(d.out.size()), 3, 9), &inv, rnd(8 * 3, 2, 10, 0.5), 11);
}

TEST(GradConv, IdentityAndMultiTerm) {
  const core::SiteSet s = random_sites(kGrid, 25, 12);
  const core::KernelMap sub = ref::submanifold_map(s, kSpatial);
  const ref::Downsample d = ref::downsample(s, kPool);
  const core::KernelMap inv = ref::inverse_map(d);
  const Index n = Index(s.size());
  check_conv(rnd(n, 3, 13), nullptr, rnd(3, 5, 14), 15);
  // y = x1 W1 + conv_sub(x2, W2) + conv_inv(x3, W3): one output, three inputs of different levels.
  Rd x1 = rnd(n, 2, 16), x2 = rnd(n, 3, 17), x3 = rnd(Index(d.out.size()), 3, 18);
  Rd w1 = rnd(2, 4, 19), w2 = rnd(27 * 3, 4, 20, 0.3), w3 = rnd(8 * 3, 4, 21);
  const std::vector<tr::ConvTerm<double>> terms = {{&x1, nullptr, &w1}, {&x2, &sub, &w2}, {&x3, &inv, &w3}};
  const Rd R = rnd(n, 4, 22);
  const auto loss = [&] { return dot(R, tr::conv_forward(terms)); };
  const std::vector<tr::ConvGrad<double>> g = tr::conv_backward(terms, R);
  ASSERT_EQ(g.size(), 3u);
  expect_gradient(g[0].dx, x1, loss, "x1");
  expect_gradient(g[1].dx, x2, loss, "x2");
  expect_gradient(g[2].dx, x3, loss, "x3");
  expect_gradient(g[0].dw, w1, loss, "w1");
  expect_gradient(g[1].dw, w2, loss, "w2");
  expect_gradient(g[2].dw, w3, loss, "w3");
}

// The training forward and ref::sparse_conv are two definitions of one conv; they must not drift. The
// shapes reach both of sparse_conv's paths (fixed-size pairs for 16 channels or K <= 8, per-offset GEMMs).
TEST(GradConv, TrainingForwardEqualsInferenceConv) {
  const core::Grid g{8, 8, 6, 3};
  const core::SiteSet s = random_sites(g, 200, 23);
  const core::KernelMap sub = ref::submanifold_map(s, kSpatial), tmp = ref::submanifold_map(s, kTemporal);
  const ref::Downsample d = ref::downsample(s, kPool);
  const core::KernelMap inv = ref::inverse_map(d);
  const Index n = Index(s.size()), n_c = Index(d.out.size());
  struct Case {
    const core::KernelMap* map;
    Index rows_in, cin, cout;
  };
  const std::vector<std::vector<Case>> cases = {
      {{&sub, n, 16, 16}},   {{&sub, n, 8, 12}},    {{&tmp, n, 32, 32}},
      {{&d.map, n, 16, 32}}, {{&inv, n_c, 64, 32}}, {{nullptr, n, 24, 16}, {&sub, n, 16, 16}, {&inv, n_c, 64, 16}}};
  uint32_t seed = 24;
  for (const auto& c : cases) {
    std::vector<tr::Rows<float>> xs, ws;
    std::vector<core::ConvWeights> cws;
    for (const Case& t : c) {
      const uint32_t K = t.map ? t.map->K : 1;
      xs.push_back(random_like<tr::Rows<float>>(t.rows_in, t.cin, seed++));
      ws.push_back(random_like<tr::Rows<float>>(K * t.cin, t.cout, seed++, 1.7 / std::sqrt(double(K * t.cin))));
      cws.emplace_back(K, uint32_t(t.cin), uint32_t(t.cout));
      cws.back().w = ws.back();
    }
    std::vector<tr::ConvTerm<float>> terms;
    std::vector<ref::ConvTerm> ref_terms;
    for (size_t i = 0; i < c.size(); ++i) {
      terms.push_back({&xs[i], c[i].map, &ws[i]});
      ref_terms.push_back({&xs[i], c[i].map, &cws[i]});
    }
    EXPECT_LE(ref::relative_error(tr::conv_forward(terms), ref::sparse_conv(ref_terms)), kConvTolerance)
        << "case with " << c.size() << " terms, cin " << c[0].cin;
  }
}

TEST(GradLinear, WithAndWithoutBias) {
  Rd x = rnd(7, 5, 30), w = rnd(5, 3, 31);
  Vd b = rnd_vec(3, 32);
  const Rd R = rnd(7, 3, 33);
  const auto with_bias = [&] { return dot(R, tr::linear_forward(x, w, &b)); };
  const tr::LinearGrad<double> g = tr::linear_backward(x, w, R);
  expect_gradient(g.dx, x, with_bias, "dx");
  expect_gradient(g.dw, w, with_bias, "dw");
  expect_gradient(g.db, b, with_bias, "db");
  const auto no_bias = [&] { return dot(R, tr::linear_forward(x, w)); };
  expect_gradient(g.dx, x, no_bias, "dx without bias");
  expect_gradient(g.dw, w, no_bias, "dw without bias");
}

TEST(GradActivation, ReluAndLeakyRelu) {
  // Kept at least 0.1 from the kink, where the finite difference would straddle it.
  Rd x = rnd(9, 4, 34).unaryExpr([](double v) { return v < 0 ? v - 0.1 : v + 0.1; });
  const Rd R = rnd(9, 4, 35);
  expect_gradient(
      tr::relu_backward(x, R), x, [&] { return dot(R, tr::relu_forward(x)); }, "relu");
  for (double slope : {0.01, 0.2})
    expect_gradient(
        tr::leaky_relu_backward(x, R, slope), x, [&] { return dot(R, tr::leaky_relu_forward(x, slope)); },
        "leaky relu");
}

TEST(GradActivation, DerivativeAtZeroFollowsPyTorch) {
  Rd x(1, 4), ones = Rd::Ones(1, 4);
  x << 0.0, -0.0, 1.0, -1.0;
  EXPECT_EQ(tr::relu_forward(x), (Rd(1, 4) << 0, 0, 1, 0).finished());
  EXPECT_EQ(tr::relu_backward(x, ones), (Rd(1, 4) << 0, 0, 1, 0).finished());
  EXPECT_EQ(tr::leaky_relu_backward(x, ones, 0.25), (Rd(1, 4) << 0.25, 0.25, 1, 0.25).finished());
  EXPECT_EQ(tr::leaky_relu_forward(x, 0.25), (Rd(1, 4) << 0, 0, 1, -0.25).finished());
}

TEST(GradConcat, SplitIsTheBackward) {
  Rd a = rnd(6, 2, 36), b = rnd(6, 3, 37), c = rnd(6, 1, 38);
  const Rd R = rnd(6, 6, 39);
  const auto loss = [&] { return dot(R, tr::concat_cols<double>({&a, &b, &c})); };
  const std::vector<Rd> g = tr::split_cols(R, {2, 3, 1});
  ASSERT_EQ(g.size(), 3u);
  expect_gradient(g[0], a, loss, "a");
  expect_gradient(g[1], b, loss, "b");
  expect_gradient(g[2], c, loss, "c");
  EXPECT_THROW(tr::split_cols(R, {2, 3}), Error);
}

TEST(GradGather, ScatterAddIsTheBackward) {
  Rd x = rnd(5, 3, 40);
  const std::vector<int32_t> index = {3, -1, 0, 3, 4, 3, -1, 1};  // repeats add up, row 2 is never read
  const Rd R = rnd(Index(index.size()), 3, 41);
  const Rd y = tr::gather(x, index);
  EXPECT_EQ(y.row(1), Rd::Zero(1, 3));
  expect_gradient(
      tr::gather_backward(R, index, 5), x, [&] { return dot(R, tr::gather(x, index)); }, "gather dx");
  EXPECT_THROW(tr::gather(x, std::vector<int32_t>{5}), Error);
}

TEST(GradScatterMean, FiniteDifferences) {
  Rd x = rnd(12, 3, 42);
  const std::vector<int32_t> site = {0, 2, 2, -1, 1, 0, 2, 4, -1, 0, 1, 4};  // site 3 and 5 are empty
  const Rd R = rnd(6, 3, 43);
  const Rd y = tr::scatter_mean(x, site, 6);
  EXPECT_EQ(y.row(3), Rd::Zero(1, 3));
  EXPECT_LT((y.row(1) - (x.row(4) + x.row(10)) / 2).norm(), 1e-15);
  expect_gradient(
      tr::scatter_mean_backward(R, site), x, [&] { return dot(R, tr::scatter_mean(x, site, 6)); }, "mean dx");
}

TEST(GradScatterMean, FloatEqualsSegmentMeanBitwise) {
  core::VoxelSpec spec;
  spec.min = {0, 0, 0};
  spec.max = {2, 2, 2};
  spec.voxel = 0.5f;
  const tr::Rows<float> points = random_like<tr::Rows<float>>(200, 3, 44, 1.2).array() + 1.0f;  // some out of range
  const std::vector<float> xyz(points.data(), points.data() + points.size());
  const std::vector<core::FramePoints> frames = {{xyz, core::Transform::identity(), 0}};
  const ref::Voxelization v = ref::voxelize(frames, spec);
  const tr::Rows<float> rows = random_like<tr::Rows<float>>(200, 16, 45);
  const tr::Rows<float> a = tr::scatter_mean(rows, v.point_site, Index(v.sites.size())), b = ref::segment_mean(rows, v);
  ASSERT_GT(v.sites.size(), 10u);
  ASSERT_EQ(a.rows(), b.rows());
  EXPECT_TRUE((a.array() == b.array()).all());
}

// BatchNorm parameters with gamma, beta and running statistics away from PyTorch's initial values.
tr::BatchNorm<double> random_bn(Index c, double eps, uint32_t seed) {
  tr::BatchNorm<double> bn = tr::BatchNorm<double>::init(c, eps);
  bn.gamma = rnd_vec(c, seed).array() * 0.3 + 1.0;
  bn.beta = rnd_vec(c, seed + 1, 0.2);
  bn.running_mean = rnd_vec(c, seed + 2, 0.2);
  bn.running_var = rnd_vec(c, seed + 3, 0.4).array() + 1.0;
  return bn;
}

TEST(GradBatchNorm, TrainingModeFiniteDifferences) {
  for (double eps : {1e-5, 1e-3}) {
    SCOPED_TRACE(eps);
    Rd x = rnd(10, 4, 50).array() * 2.0 + 0.5;
    tr::BatchNorm<double> bn = random_bn(4, eps, 51);
    const Rd R = rnd(10, 4, 55);
    const auto loss = [&] {
      tr::BatchNormCache<double> c;
      return dot(R, tr::batch_norm_train(x, bn, c));
    };
    tr::BatchNormCache<double> cache;
    tr::batch_norm_train(x, bn, cache);
    const tr::BatchNormGrad<double> g = tr::batch_norm_backward(bn, cache, R);
    expect_gradient(g.dx, x, loss, "bn dx");
    expect_gradient(g.dgamma, bn.gamma, loss, "bn dgamma");
    expect_gradient(g.dbeta, bn.beta, loss, "bn dbeta");
  }
}

// Values worked by hand from PyTorch's definition: normalise with the biased variance, track the unbiased.
TEST(GradBatchNorm, RunningStatisticsFollowPyTorch) {
  Rd x(4, 2);
  x << 1, 0, 2, 0, 3, 2, 4, 2;  // means 2.5 and 1; biased variances 1.25 and 1; unbiased 5/3 and 4/3
  tr::BatchNorm<double> bn = tr::BatchNorm<double>::init(2);
  tr::BatchNormCache<double> cache;
  const Rd y = tr::batch_norm_train(x, bn, cache);
  EXPECT_EQ(bn.running_mean, Vd::Zero(2)) << "the forward alone leaves the running statistics alone";
  EXPECT_NEAR(y(0, 0), (1 - 2.5) / std::sqrt(1.25 + 1e-5), 1e-15);
  EXPECT_NEAR(y(3, 1), (2 - 1) / std::sqrt(1 + 1e-5), 1e-15);
  tr::update_running_stats(bn, cache);
  EXPECT_NEAR(bn.running_mean(0), 0.25, 1e-15);
  EXPECT_NEAR(bn.running_mean(1), 0.1, 1e-15);
  EXPECT_NEAR(bn.running_var(0), 0.9 + 0.1 * 5.0 / 3.0, 1e-15);
  EXPECT_NEAR(bn.running_var(1), 0.9 + 0.1 * 4.0 / 3.0, 1e-15);
  bn.momentum = 0.5;
  tr::update_running_stats(bn, cache);
  EXPECT_NEAR(bn.running_mean(0), 0.5 * 0.25 + 0.5 * 2.5, 1e-15);
}

TEST(GradBatchNorm, EvalModeAndFold) {
  const tr::BatchNorm<double> bn = random_bn(5, 1e-3, 60);
  const Rd x = rnd(8, 5, 64);
  const tr::BnAffine<double> a = tr::batch_norm_fold(bn);
  const Rd y = tr::batch_norm_eval(x, bn);
  for (Index c = 0; c < 5; ++c) {
    EXPECT_NEAR(a.scale(c), bn.gamma(c) / std::sqrt(bn.running_var(c) + 1e-3), 1e-15);
    EXPECT_NEAR(a.shift(c), bn.beta(c) - bn.running_mean(c) * a.scale(c), 1e-15);
    for (Index i = 0; i < 8; ++i)
      EXPECT_NEAR(y(i, c),
                  (x(i, c) - bn.running_mean(c)) / std::sqrt(bn.running_var(c) + 1e-3) * bn.gamma(c) + bn.beta(c),
                  1e-14);
  }
}

tr::BatchNorm<float> checkpoint_bn(const core::TensorMap& w, const std::string& prefix, double eps) {
  tr::BatchNorm<float> bn;
  const auto vec = [&](const char* leaf) {
    const std::vector<float>& d = w.at(prefix + "." + leaf).data;
    return tr::RowVec<float>(Eigen::Map<const tr::RowVec<float>>(d.data(), Index(d.size())));
  };
  bn.gamma = vec("weight");
  bn.beta = vec("bias");
  bn.running_mean = vec("running_mean");
  bn.running_var = vec("running_var");
  bn.eps = eps;
  return bn;
}

// The fold the trained weights will go through and the one the engine loads them with are one definition.
TEST(GradBatchNorm, FoldEqualsGraphBuilderBitwise) {
  const core::TensorMap w = model::random_flow4d_weights(7);
  const model::ModelGraph g = model::build_flow4d_graph(model::ModelConfig{}, w);
  const tr::BnAffine<float> vfe = tr::batch_norm_fold(checkpoint_bn(w, "embedder_4D.feature_net.pfn_layers.0.1", 1e-3));
  const std::vector<float>& pfn = w.at("embedder_4D.feature_net.pfn_layers.0.0.weight").data;
  for (int o = 0; o < 16; ++o) {
    EXPECT_EQ(g.vfe_b[o], vfe.shift(o));
    for (int i = 0; i < 9; ++i) EXPECT_EQ(g.vfe_w(i, o), pfn[o * 9 + i] * vfe.scale(o));
  }
  const tr::BnAffine<float> head = tr::batch_norm_fold(checkpoint_bn(w, "pointhead_3D.PPmodel_flow.1", 1e-5));
  const std::vector<float>& w1 = w.at("pointhead_3D.PPmodel_flow.0.weight").data;
  const std::vector<float>& b1 = w.at("pointhead_3D.PPmodel_flow.0.bias").data;
  for (int o = 0; o < 32; ++o) {
    EXPECT_EQ(g.head_b1[o], b1[o] * head.scale(o) + head.shift(o));
    for (int i = 0; i < 32; ++i) EXPECT_EQ(g.head_w1(i, o), w1[o * 32 + i] * head.scale(o));
  }
}

TEST(GradBatchNorm, OneRowThrowsLikePyTorch) {
  tr::BatchNormCache<double> cache;
  EXPECT_THROW(tr::batch_norm_train(rnd(1, 3, 70), tr::BatchNorm<double>::init(3), cache), Error);
  EXPECT_THROW(tr::batch_norm_train(rnd(4, 2, 71), tr::BatchNorm<double>::init(3), cache), Error);
}

TEST(GradVfe, ChainIsDifferentiableInItsWeights) {
  const Rd features = rnd(20, 9, 80, 2.0);  // data: never perturbed
  const std::vector<int32_t> site = {0, 1, 1, 2, -1, 3, 0, 2, 2, 4, -1, 1, 3, 3, 0, 4, 2, -1, 1, 0};  // site 5 empty
  tr::VfeParams<double> p{rnd(9, 16, 81, 0.5), random_bn(16, 1e-3, 82)};
  const Rd Rv = rnd(6, 16, 86), Rp = rnd(20, 16, 87);
  for (bool with_points : {true, false}) {
    SCOPED_TRACE(with_points);
    const auto loss = [&] {
      tr::VfeCache<double> c;
      const tr::VfeOutput<double> out = tr::vfe_forward(features, site, 6, p, c);
      return dot(Rv, out.voxel_feats) + (with_points ? dot(Rp, out.point_feats) : 0.0);
    };
    tr::VfeCache<double> cache;
    const tr::VfeOutput<double> out = tr::vfe_forward(features, site, 6, p, cache);
    EXPECT_EQ(out.point_feats.row(4), Rd::Zero(1, 16));
    EXPECT_EQ(out.voxel_feats.row(5), Rd::Zero(1, 16));
    const tr::VfeGrad<double> g = tr::vfe_backward(p, cache, Rv, with_points ? &Rp : nullptr);
    expect_gradient(g.dw, p.w, loss, "vfe dw");
    expect_gradient(g.dgamma, p.bn.gamma, loss, "vfe dgamma");
    expect_gradient(g.dbeta, p.bn.beta, loss, "vfe dbeta");
  }
}

TEST(GradHead, AllWeightsAndInputs) {
  Rd voxel = rnd(6, 16, 90), points = rnd(12, 16, 91);
  const std::vector<int32_t> site = {0, 0, 1, 3, 5, 2, 2, 2, -1, 4, 1, 3};
  tr::HeadParams<double> p{rnd(32, 32, 92, 0.3), rnd_vec(32, 93, 0.1), random_bn(32, 1e-5, 94), rnd(32, 3, 98, 0.3),
                           rnd_vec(3, 99, 0.1)};
  const Rd R = rnd(12, 3, 100);
  const auto loss = [&] {
    tr::HeadCache<double> c;
    return dot(R, tr::head_forward(voxel, site, points, p, c));
  };
  tr::HeadCache<double> cache;
  tr::head_forward(voxel, site, points, p, cache);
  const tr::HeadGrad<double> g = tr::head_backward(p, cache, R);
  expect_gradient(g.d_voxel_feats, voxel, loss, "d voxel feats");
  expect_gradient(g.d_point_feats, points, loss, "d point feats");
  expect_gradient(g.dw1, p.w1, loss, "dw1");
  expect_gradient(g.db1, p.b1, loss, "db1");  // ~0: BatchNorm removes the shift
  expect_gradient(g.dgamma, p.bn.gamma, loss, "dgamma");
  expect_gradient(g.dbeta, p.bn.beta, loss, "dbeta");
  expect_gradient(g.dw2, p.w2, loss, "dw2");
  expect_gradient(g.db2, p.b2, loss, "db2");
}

// conv (spatial) -> BN(train) -> activation -> conv (temporal), the pattern of every STDB step.
TEST(GradChain, ConvBatchNormActivationConv) {
  const core::SiteSet s = random_sites(kGrid, 30, 110);
  const core::KernelMap sub = ref::submanifold_map(s, kSpatial), tmp = ref::submanifold_map(s, kTemporal);
  const Index n = Index(s.size());
  Rd x = rnd(n, 4, 111), w1 = rnd(27 * 4, 6, 112, 0.3), w2 = rnd(3 * 6, 3, 113, 0.5);
  tr::BatchNorm<double> bn = random_bn(6, 1e-5, 114);
  const Rd R = rnd(n, 3, 118);
  for (bool leaky : {false, true}) {
    SCOPED_TRACE(leaky);
    const auto act = [&](const Rd& a) { return leaky ? tr::leaky_relu_forward(a) : tr::relu_forward(a); };
    const auto loss = [&] {
      tr::BatchNormCache<double> c;
      return dot(R, tr::conv_forward(act(tr::batch_norm_train(tr::conv_forward(x, &sub, w1), bn, c)), &tmp, w2));
    };
    tr::BatchNormCache<double> c;
    const Rd z = tr::conv_forward(x, &sub, w1), a = tr::batch_norm_train(z, bn, c), h = act(a);
    const tr::ConvGrad<double> g2 = tr::conv_backward(h, &tmp, w2, R);
    const Rd da = leaky ? tr::leaky_relu_backward(a, g2.dx) : tr::relu_backward(a, g2.dx);
    const tr::BatchNormGrad<double> gb = tr::batch_norm_backward(bn, c, da);
    const tr::ConvGrad<double> g1 = tr::conv_backward(x, &sub, w1, gb.dx);
    expect_gradient(g2.dw, w2, loss, "w2");
    expect_gradient(gb.dgamma, bn.gamma, loss, "gamma");
    expect_gradient(gb.dbeta, bn.beta, loss, "beta");
    expect_gradient(g1.dw, w1, loss, "w1");
    expect_gradient(g1.dx, x, loss, "x");
  }
}

// Zero rows everywhere (no sites, no points): every op returns correctly shaped empty or zero results.
TEST(GradEmpty, ZeroRowsDoNotCrash) {
  const core::SiteSet s = core::site_set_from_coords({}, kGrid);
  const core::KernelMap sub = ref::submanifold_map(s, kSpatial);
  const ref::Downsample d = ref::downsample(s, kPool);
  const core::KernelMap inv = ref::inverse_map(d);
  const Rd x(0, 3), w = rnd(27 * 3, 4, 120), w8 = rnd(8 * 3, 4, 121), w1 = rnd(3, 4, 122);
  for (const auto& [map, weight] : {std::pair{&sub, &w}, std::pair{&d.map, &w8}, std::pair{&inv, &w8},
                                    std::pair<const core::KernelMap*, const Rd*>{nullptr, &w1}}) {
    const Rd y = tr::conv_forward(x, map, *weight);
    EXPECT_EQ(y.rows(), 0);
    EXPECT_EQ(y.cols(), 4);
    const tr::ConvGrad<double> g = tr::conv_backward(x, map, *weight, y);
    EXPECT_EQ(g.dx.rows(), 0);
    EXPECT_EQ(g.dw, Rd::Zero(weight->rows(), 4));
  }
  const tr::LinearGrad<double> lg = tr::linear_backward(x, w1, Rd(0, 4));
  EXPECT_EQ(lg.db, Vd::Zero(4));
  EXPECT_EQ(tr::linear_forward(x, w1).rows(), 0);
  EXPECT_EQ(tr::relu_backward(x, x).rows(), 0);
  EXPECT_EQ(tr::leaky_relu_backward(x, x).rows(), 0);
  EXPECT_EQ(tr::concat_cols<double>({&x, &x}).cols(), 6);
  EXPECT_EQ(tr::split_cols(Rd(0, 6), {3, 3})[1].cols(), 3);
  EXPECT_EQ(tr::gather(x, {}).rows(), 0);
  EXPECT_EQ(tr::gather_backward(x, {}, 2), Rd::Zero(2, 3));
  EXPECT_EQ(tr::scatter_mean(x, {}, 2), Rd::Zero(2, 3));
  EXPECT_EQ(tr::scatter_mean_backward(Rd(Rd::Zero(2, 3)), {}).rows(), 0);
  tr::BatchNorm<double> bn = random_bn(3, 1e-5, 123);
  const tr::BatchNorm<double> before = bn;
  tr::BatchNormCache<double> bc;
  EXPECT_EQ(tr::batch_norm_train(x, bn, bc).rows(), 0);
  tr::update_running_stats(bn, bc);
  EXPECT_EQ(bn.running_var, before.running_var);
  EXPECT_EQ(tr::batch_norm_backward(bn, bc, x).dgamma, Vd::Zero(3));
  tr::VfeParams<double> vp{rnd(9, 16, 124), tr::BatchNorm<double>::init(16, 1e-3)};
  tr::VfeCache<double> vc;
  const tr::VfeOutput<double> vo = tr::vfe_forward(Rd(0, 9), {}, 0, vp, vc);
  EXPECT_EQ(tr::vfe_backward(vp, vc, vo.voxel_feats, &vo.point_feats).dw, Rd::Zero(9, 16));
  tr::HeadParams<double> hp{rnd(32, 32, 125), Vd::Zero(32), tr::BatchNorm<double>::init(32), rnd(32, 3, 126),
                            Vd::Zero(3)};
  tr::HeadCache<double> hc;
  const Rd flow = tr::head_forward(Rd(0, 16), {}, Rd(0, 16), hp, hc);
  EXPECT_EQ(flow.rows(), 0);
  EXPECT_EQ(tr::head_backward(hp, hc, flow).dw1, Rd::Zero(32, 32));
}

}  // namespace
}  // namespace flow4d
