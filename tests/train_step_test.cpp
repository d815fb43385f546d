// The loss and optimizer halves of a training step (train/deflow_loss.h, adam.h): the DeFlow
// loss against central finite differences in double and against hand-computed cases; Adam against its
// formula, a quadratic it must minimise and an interrupted run it must reproduce bit for bit; gradient
// clipping and the learning-rate schedule against their closed forms.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "flow4d/error.h"
#include "train/adam.h"
#include "train/deflow_loss.h"
#include "tests/finite_difference.h"

namespace flow4d {
namespace {

namespace tr = train;
using Index = Eigen::Index;
using test::kGradTolerance;  // tests/finite_difference.h says why these values
using test::kStep;
using test::Rd;
using test::Rf;

Rd rows3(std::initializer_list<std::array<double, 3>> r) {
  Rd m(Index(r.size()), 3);
  Index i = 0;
  for (const auto& row : r) m.row(i++) << row[0], row[1], row[2];
  return m;
}

// A random direction times a length drawn from [lo, hi].
Eigen::RowVector3d random_vector(std::mt19937& rng, double lo, double hi) {
  std::normal_distribution<double> n(0, 1);
  Eigen::RowVector3d d(n(rng), n(rng), n(rng));
  return d.normalized() * std::uniform_real_distribution<double>(lo, hi)(rng);
}

// ---- DeFlow loss ---------------------------------------------------------------------------------------

// Four points per group, each well inside its speed band (|gt| / 0.1 at most 0.3, within 0.45..0.95, at
// least 1.2) and at least 0.05 m from its prediction, so no difference step crosses a boundary or e = 0.
// Point 12 is masked out: its gradient must be zero, as the numeric one is. Both weightings: under
// `relative` the fast points' weights (1 m/s / speed, 0.17 to 0.83 here) enter value and gradient alike.
TEST(TrainLoss, GradientMatchesFiniteDifferences) {
  std::mt19937 rng(7);
  const double bands[3][2] = {{0.0, 0.03}, {0.045, 0.095}, {0.12, 0.6}};
  Rd gt(13, 3), pred(13, 3);
  for (Index i = 0; i < 13; ++i) {
    const auto& band = bands[i % 3];
    gt.row(i) = random_vector(rng, band[0], band[1]);
    pred.row(i) = gt.row(i) + random_vector(rng, 0.05, 0.5);
  }
  std::vector<uint8_t> valid(13, 1);
  valid[12] = 0;

  for (const tr::DeflowWeighting w : {tr::DeflowWeighting::metres, tr::DeflowWeighting::relative}) {
    SCOPED_TRACE(int(w));
    const tr::DeflowLoss<double> analytic = tr::deflow_loss(pred, gt, valid, w);
    EXPECT_EQ(analytic.group_count, (std::array<int64_t, 3>{4, 4, 4}));
    Rd numeric(13, 3);
    for (Index i = 0; i < pred.size(); ++i) {
      const double keep = pred.data()[i];
      pred.data()[i] = keep + kStep;
      const double up = tr::deflow_loss(pred, gt, valid, w).loss;
      pred.data()[i] = keep - kStep;
      const double down = tr::deflow_loss(pred, gt, valid, w).loss;
      pred.data()[i] = keep;
      numeric.data()[i] = (up - down) / (2 * kStep);
    }
    const double error =
        (analytic.dpred - numeric).cwiseAbs().maxCoeff() / std::max(1.0, numeric.cwiseAbs().maxCoeff());
    EXPECT_LE(error, kGradTolerance);
    EXPECT_EQ(analytic.dpred.row(12).norm(), 0.0);
  }
}

// `relative` leaves points up to 1 m/s alone and divides a faster point's error by its speed in m/s: the
// 2 m/s point's error 2 counts 1 and the 4 m/s point's 2 counts 0.5, so the fast mean is 0.75 and each
// fast gradient row is its unit direction times weight / 2.
TEST(TrainLoss, RelativeWeightingDividesFastErrorsBySpeed) {
  const Rd gt = rows3({{0, 0, 0}, {0.1, 0, 0}, {0.2, 0, 0}, {0, 0.4, 0}});  // 0, 1 (mid), 2 and 4 m/s
  const Rd pred = rows3({{3, 4, 0}, {0.1, 0, 1}, {0.2, 2, 0}, {0, 0.4, -2}});
  const auto r = tr::deflow_loss(pred, gt, {}, tr::DeflowWeighting::relative);
  EXPECT_EQ(r.group_count, (std::array<int64_t, 3>{1, 1, 2}));
  EXPECT_DOUBLE_EQ(r.group_mean[0], 5.0);
  EXPECT_DOUBLE_EQ(r.group_mean[1], 1.0);
  EXPECT_DOUBLE_EQ(r.group_mean[2], 0.75);
  EXPECT_DOUBLE_EQ(r.loss, 6.75);
  const Rd expected = rows3({{0.6, 0.8, 0}, {0, 0, 1}, {0, 0.25, 0}, {0, 0, -0.125}});
  EXPECT_LE((r.dpred - expected).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_DOUBLE_EQ(tr::deflow_loss(pred, gt, {}).group_mean[2], 2.0);  // metres: the plain mean
  EXPECT_EQ(tr::deflow_weight(tr::DeflowWeighting::relative, 0.1, 0.0, 0.0), 1.0);
  EXPECT_EQ(tr::deflow_weight(tr::DeflowWeighting::metres, 3.0, 0.0, 0.0), 1.0);
}

// One point per group, errors 5, 1 and 2 along axis directions: L = 5 + 1 + 2, and each gradient row is
// the unit direction of its error (its group has one point).
TEST(TrainLoss, HandComputedOnePointPerGroup) {
  const Rd gt = rows3({{0, 0, 0}, {0.05, 0, 0}, {0.2, 0, 0}});  // speeds 0, 0.5, 2 m/s
  const Rd pred = rows3({{3, 4, 0}, {0.05, 0, 1}, {0.2, 2, 0}});
  const auto r = tr::deflow_loss(pred, gt, {});
  EXPECT_DOUBLE_EQ(r.loss, 8.0);
  EXPECT_EQ(r.group_count, (std::array<int64_t, 3>{1, 1, 1}));
  EXPECT_DOUBLE_EQ(r.group_mean[0], 5.0);
  EXPECT_DOUBLE_EQ(r.group_mean[1], 1.0);
  EXPECT_DOUBLE_EQ(r.group_mean[2], 2.0);
  const Rd expected = rows3({{0.6, 0.8, 0}, {0, 0, 1}, {0, 1, 0}});
  EXPECT_LE((r.dpred - expected).cwiseAbs().maxCoeff(), 1e-15);
}

// No mid point: the slow mean (5 + 1) / 2 plus the fast 2, the empty group adding nothing (not NaN), and
// the slow rows carrying the 1 / 2 of their mean.
TEST(TrainLoss, HandComputedEmptyGroup) {
  const Rd gt = rows3({{0, 0, 0}, {0.01, 0, 0}, {0.2, 0, 0}});  // speeds 0, 0.1, 2 m/s
  const Rd pred = rows3({{3, 4, 0}, {0.01, -1, 0}, {0.2, 0, -2}});
  const auto r = tr::deflow_loss(pred, gt, {});
  EXPECT_DOUBLE_EQ(r.loss, 5.0);
  EXPECT_EQ(r.group_count, (std::array<int64_t, 3>{2, 0, 1}));
  EXPECT_EQ(r.group_mean[1], 0.0);
  const Rd expected = rows3({{0.3, 0.4, 0}, {0, -0.5, 0}, {0, 0, -1}});
  EXPECT_LE((r.dpred - expected).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(TrainLoss, BoundariesBelongToTheMidGroup) {
  EXPECT_EQ(tr::deflow_group(0.1, 0.0, 0.0), tr::DeflowGroup::mid);  // exactly 1 m/s
  EXPECT_EQ(tr::deflow_group(0.1f, 0.0f, 0.0f), tr::DeflowGroup::mid);
  EXPECT_EQ(tr::deflow_group(0.1001, 0.0, 0.0), tr::DeflowGroup::fast);
  EXPECT_EQ(tr::deflow_group(0.0399, 0.0, 0.0), tr::DeflowGroup::slow);
  EXPECT_EQ(tr::deflow_group(0.0, 0.0401, 0.0), tr::DeflowGroup::mid);
}

TEST(TrainLoss, AllInvalidGivesZero) {
  const Rd gt = rows3({{0, 0, 0}, {0.05, 0, 0}, {0.2, 0, 0}});
  const Rd pred = rows3({{3, 4, 0}, {0.05, 0, 1}, {0.2, 2, 0}});
  const std::vector<uint8_t> none(3, 0);
  const auto r = tr::deflow_loss(pred, gt, none);
  EXPECT_EQ(r.loss, 0.0);
  EXPECT_EQ(r.group_count, (std::array<int64_t, 3>{0, 0, 0}));
  EXPECT_EQ(r.dpred.cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(tr::deflow_loss(Rd(0, 3), Rd(0, 3), {}).loss, 0.0);
}

// A NaN in one gt component or an infinity in pred drops the whole point: the loss is the one of the
// remaining points and no NaN reaches the gradient.
TEST(TrainLoss, NonFinitePointsAreDropped) {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  const Rd gt = rows3({{0, 0, 0}, {0.05, nan, 0}, {0.2, 0, 0}, {0.01, 0, 0}});
  const Rd pred = rows3({{3, 4, 0}, {0.05, 0, 1}, {0.2, 2, 0}, {inf, 0, 0}});
  const auto r = tr::deflow_loss(pred, gt, {});
  EXPECT_DOUBLE_EQ(r.loss, 7.0);  // 5 (slow) + 2 (fast)
  EXPECT_EQ(r.group_count, (std::array<int64_t, 3>{1, 0, 1}));
  EXPECT_TRUE(r.dpred.allFinite());
  EXPECT_EQ(r.dpred.row(1).norm(), 0.0);
  EXPECT_EQ(r.dpred.row(3).norm(), 0.0);
}

// e = 0 has no derivative; it is defined as 0 (PyTorch's norm backward), not NaN from 0 / 0.
TEST(TrainLoss, ZeroErrorHasZeroGradient) {
  const Rd gt = rows3({{0.05, 0, 0}, {0.05, 0, 0}});
  const Rd pred = rows3({{0.05, 0, 0}, {0.05, 0, 2}});
  const auto r = tr::deflow_loss(pred, gt, {});
  EXPECT_DOUBLE_EQ(r.loss, 1.0);
  EXPECT_EQ(r.dpred.row(0).norm(), 0.0);
  EXPECT_DOUBLE_EQ(r.dpred(1, 2), 0.5);
}

TEST(TrainLoss, FloatAgreesWithDoubleAndShapesAreChecked) {
  const Rd gt = rows3({{0, 0.01, 0}, {0.05, 0, 0}, {0.2, 0, 0.1}});
  const Rd pred = rows3({{0.3, 0.4, 0.1}, {0.05, 0.2, 1}, {-0.2, 2, 0}});
  const auto d = tr::deflow_loss(pred, gt, {});
  const auto f = tr::deflow_loss(Rf(pred.cast<float>()), Rf(gt.cast<float>()), {});
  EXPECT_NEAR(f.loss, d.loss, 1e-6 * d.loss);
  EXPECT_LE((f.dpred.cast<double>() - d.dpred).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_THROW(tr::deflow_loss(pred, Rd(2, 3), {}), Error);
  EXPECT_THROW(tr::deflow_loss(Rd(3, 2), Rd(3, 2), {}), Error);
  const std::vector<uint8_t> short_mask(2, 1);
  EXPECT_THROW(tr::deflow_loss(pred, gt, short_mask), Error);
}

// ---- Adam ----------------------------------------------------------------------------------------------

Rd row(std::initializer_list<double> v) {
  Rd m(1, Index(v.size()));
  Index i = 0;
  for (double x : v) m(0, i++) = x;
  return m;
}

// f(x, y) = (x - 1)^2 + 10 (y + 2)^2, badly scaled on purpose: Adam's per-coordinate step ignores it.
TEST(TrainAdam, ConvergesOnQuadratic) {
  tr::ParamSet<double> params{{"xy", row({0, 0})}};
  tr::Adam<double> adam({.lr = 0.02});
  for (int s = 0; s < 3000; ++s) {
    const Rd& p = params.at("xy");
    adam.step(params, {{"xy", row({2 * (p(0, 0) - 1), 20 * (p(0, 1) + 2)})}});
  }
  EXPECT_NEAR(params.at("xy")(0, 0), 1.0, 1e-3);
  EXPECT_NEAR(params.at("xy")(0, 1), -2.0, 1e-3);
}

// After one step mhat = g and vhat = g^2, so each parameter moves by lr * g / (|g| + eps) ~ lr * sign(g).
TEST(TrainAdam, FirstStepIsTheFormula) {
  const Rd p0 = row({0.5, -1.0, 2.0, 0.0});
  const Rd g = row({0.3, -0.02, 4.0, -1e-3});
  tr::ParamSet<double> params{{"w", p0}};
  tr::Adam<double> adam;
  adam.step(params, {{"w", g}});
  for (Index i = 0; i < 4; ++i) {
    const double moved = p0(0, i) - params.at("w")(0, i);
    EXPECT_NEAR(moved, 1e-3 * g(0, i) / (std::abs(g(0, i)) + 1e-8), 1e-15);
    EXPECT_NEAR(moved, 1e-3 * (g(0, i) > 0 ? 1 : -1), 1e-3 * 2e-5);  // eps / |g| <= 1e-5 here
  }
  EXPECT_EQ(adam.state().step, 1);
  const auto& mv = adam.state().moments.at("w");
  EXPECT_LE((mv.m - 0.1 * g).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_LE((mv.v - 0.001 * g.cwiseProduct(g)).cwiseAbs().maxCoeff(), 1e-15);
}

// PyTorch's Adam L2: the moments see g + weight_decay * p.
TEST(TrainAdam, WeightDecayJoinsTheGradient) {
  tr::ParamSet<double> params{{"w", row({2.0, -3.0})}};
  tr::Adam<double> adam({.weight_decay = 0.5});
  adam.step(params, {{"w", row({0.1, 0.1})}});
  const Rd expected_g = row({0.1 + 1.0, 0.1 - 1.5});
  EXPECT_LE((adam.state().moments.at("w").m - 0.1 * expected_g).cwiseAbs().maxCoeff(), 1e-15);
}

// Deterministic pseudo-gradients for step s, so two runs see the same sequence.
tr::ParamSet<float> gradients_at(int s, const tr::ParamSet<float>& params) {
  tr::ParamSet<float> g;
  std::mt19937 rng(1000 + s);
  std::normal_distribution<float> n(0, 1);
  for (const auto& [key, p] : params) {
    Rf r(p.rows(), p.cols());
    for (Index i = 0; i < r.size(); ++i) r.data()[i] = n(rng) + 0.1f * p.data()[i];
    g[key] = r;
  }
  return g;
}

void train(tr::Adam<float>& adam, tr::ParamSet<float>& params, const tr::LrSchedule& lr, int from, int to) {
  for (int s = from; s < to; ++s) {
    auto g = gradients_at(s, params);
    tr::clip_grad_norm(g, 2.0);
    adam.step(params, g, lr.at(adam.state().step));
  }
}

// A checkpoint of (parameters, AdamState) after k steps, restored into a fresh optimizer, continues
// exactly as the uninterrupted run: bit for bit, the property a resumed training run relies on.
TEST(TrainAdam, SavedStateResumesBitwise) {
  const tr::ParamSet<float> init{{"conv.weight", Rf::Constant(4, 3, 0.25f)}, {"bn.bias", Rf::Constant(1, 3, -0.5f)}};
  const tr::LrSchedule lr{
      .kind = tr::LrSchedule::Kind::cosine, .lr = 1e-2, .lr_min = 1e-4, .total_steps = 12, .warmup_steps = 3};
  const tr::AdamOptions options{.weight_decay = 1e-4};

  tr::ParamSet<float> straight = init;
  tr::Adam<float> a(options);
  train(a, straight, lr, 0, 12);

  tr::ParamSet<float> resumed = init;
  tr::Adam<float> first(options);
  train(first, resumed, lr, 0, 5);
  const tr::AdamState<float> saved = first.state();  // what a checkpoint writer would store
  tr::Adam<float> second(options);
  second.load_state(saved);
  train(second, resumed, lr, 5, 12);

  EXPECT_EQ(second.state().step, 12);
  for (const auto& [key, p] : straight) {
    EXPECT_TRUE(p == resumed.at(key)) << key;
    EXPECT_TRUE(a.state().moments.at(key).m == second.state().moments.at(key).m) << key;
    EXPECT_TRUE(a.state().moments.at(key).v == second.state().moments.at(key).v) << key;
  }
}

TEST(TrainAdam, MismatchedSetsThrow) {
  tr::ParamSet<double> params{{"a", row({1, 2})}};
  tr::Adam<double> adam;
  EXPECT_THROW(adam.step(params, {{"b", row({1, 2})}}), Error);
  EXPECT_THROW(adam.step(params, {{"a", row({1, 2, 3})}}), Error);
  EXPECT_THROW(adam.step(params, {}), Error);
  tr::AdamState<double> bad{.step = 3, .moments = {{"a", {row({0, 0, 0}), row({0, 0, 0})}}}};
  adam.load_state(bad);
  EXPECT_THROW(adam.step(params, {{"a", row({1, 2})}}), Error);
  EXPECT_THROW(adam.load_state({.step = 3, .moments = {}}), Error);
}

// ---- Clipping and schedule -----------------------------------------------------------------------------

// Gradients (3, 4) and (12): total norm 13.
TEST(TrainAdam, ClipScalesALargeGradientAndLeavesASmallOne) {
  tr::ParamSet<double> g{{"a", row({3, 4})}, {"b", row({12})}};
  EXPECT_DOUBLE_EQ(tr::clip_grad_norm(g, 1.0), 13.0);
  const double coef = 1.0 / (13.0 + 1e-6);
  EXPECT_NEAR(g.at("a")(0, 0), 3 * coef, 1e-15);
  EXPECT_NEAR(g.at("b")(0, 0), 12 * coef, 1e-15);
  const double clipped = std::sqrt(g.at("a").squaredNorm() + g.at("b").squaredNorm());
  EXPECT_NEAR(clipped, 1.0, 1e-6);

  tr::ParamSet<double> small{{"a", row({3, 4})}, {"b", row({12})}};
  EXPECT_DOUBLE_EQ(tr::clip_grad_norm(small, 20.0), 13.0);
  EXPECT_TRUE(small.at("a") == row({3, 4}));
  EXPECT_TRUE(small.at("b") == row({12}));

  tr::ParamSet<double> broken{{"a", row({std::numeric_limits<double>::infinity(), 1})}};
  EXPECT_FALSE(std::isfinite(tr::clip_grad_norm(broken, 1.0)));
  EXPECT_EQ(broken.at("a")(0, 1), 1.0);
}

TEST(TrainAdam, CosineScheduleEndpointsAndMidpoint) {
  const tr::LrSchedule s{
      .kind = tr::LrSchedule::Kind::cosine, .lr = 1e-3, .lr_min = 1e-5, .total_steps = 110, .warmup_steps = 10};
  EXPECT_NEAR(s.at(0), 1e-4, 1e-18);  // warm-up: lr * 1 / 10
  EXPECT_NEAR(s.at(9), 1e-3, 1e-18);
  EXPECT_NEAR(s.at(10), 1e-3, 1e-18);  // the cosine's first step
  EXPECT_NEAR(s.at(60), (1e-3 + 1e-5) / 2, 1e-18);
  EXPECT_NEAR(s.at(110), 1e-5, 1e-18);
  EXPECT_NEAR(s.at(500), 1e-5, 1e-18);
  for (int64_t t = 10; t < 110; ++t) EXPECT_GE(s.at(t), s.at(t + 1));

  const tr::LrSchedule no_warmup{.kind = tr::LrSchedule::Kind::cosine, .lr = 2e-3, .lr_min = 0, .total_steps = 4};
  EXPECT_DOUBLE_EQ(no_warmup.at(0), 2e-3);
  EXPECT_NEAR(no_warmup.at(2), 1e-3, 1e-18);
  EXPECT_NEAR(no_warmup.at(4), 0.0, 1e-18);
  EXPECT_THROW((tr::LrSchedule{.kind = tr::LrSchedule::Kind::cosine, .total_steps = 5, .warmup_steps = 5}.at(0)),
               Error);
}

TEST(TrainAdam, ConstantScheduleWithWarmup) {
  const tr::LrSchedule s{.lr = 4e-3, .warmup_steps = 4};
  EXPECT_DOUBLE_EQ(s.at(0), 1e-3);
  EXPECT_DOUBLE_EQ(s.at(3), 4e-3);
  EXPECT_DOUBLE_EQ(s.at(1000), 4e-3);
  EXPECT_DOUBLE_EQ(tr::LrSchedule{.lr = 5e-4}.at(0), 5e-4);
}

}  // namespace
}  // namespace flow4d
