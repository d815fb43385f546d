#pragma once
// The whole trainable network's backward (train/network.h) against central finite differences in double,
// for any model the graph describes: tests/train_network_test.cpp checks Flow4D's block types with it,
// tests/deltaflow_train_test.cpp DeltaFlow.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "train/network.h"

namespace flow4d::test {

// Central differences on L = sum(R .* residual) in double. The network is piecewise smooth: every ReLU and
// LeakyReLU has a kink at 0, and a parameter of the first levels moves ~1e5 activations (by up to ~50 h), so
// at h = 1e-5 some of them cross their kink between the two evaluations and the difference quotient is off
// by ~1e-3 (observed; it then moves erratically, not smoothly, as h shrinks). So the step is made kink-free
// instead: h starts at 1e-5 and is quartered until no activation input of the network (VFE, every
// activated conv, head) has a different sign at p - h or p + h than at p. Then L is smooth on
// [p - h, p + h] and the central difference is exact up to ~h^2 |L'''| + 1e-16 |L| / h. Entries are
// compared as |analytic - numeric| <= 1e-5 * max(|numeric|, 1e-3 * the largest |numeric| checked): the
// worst seen is 1.4e-6 (the VFE's gamma, which needs h ~ 2e-9, where rounding is ~1e-6 of it); a wrong or
// missing term is >= 1e-3.
inline constexpr double kFdStartStep = 1e-5, kFdMinStep = 1e-9;
inline constexpr double kFdTolerance = 1e-5;

using NetRows = train::Rows<double>;

inline NetRows random_net_rows(Eigen::Index rows, Eigen::Index cols, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  NetRows m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = u(rng);
  return m;
}

// The sign of every activation's input: where L has its kinks. ReLU and LeakyReLU (slope > 0) keep the
// sign of their input where it is positive, so the activated slot shows it.
inline std::vector<bool> kink_signature(const train::TrainableFlow4D<double>& net,
                                        const train::Flow4DCache<double>& c) {
  std::vector<bool> s;
  const auto add = [&](const NetRows& m) {
    for (Eigen::Index i = 0; i < m.size(); ++i) s.push_back(m.data()[i] > 0);
  };
  add(c.vfe.a);
  for (const model::ConvStep& st : net.graph().steps)
    if (st.act != core::Activation::None) add(c.slots[size_t(st.output)]);
  add(c.head.a);
  return s;
}

// L = sum(R .* residual) of a training forward on a fixed geometry, and central differences of it.
struct FiniteDifferences {
  train::TrainableFlow4D<double>& net;
  const train::SampleGeometry& geometry;
  const NetRows& R;
  std::vector<bool> base;  // the kink signature at the unperturbed parameters

  double loss(std::vector<bool>& signature) const {
    train::Flow4DCache<double> cache;
    const double l = (R.array() * net.forward(geometry, cache, train::Mode::Train).array()).sum();
    signature = kink_signature(net, cache);
    return l;
  }
  // dL/d(key[index]) with the largest step (from kFdStartStep, quartered) that crosses no kink; h = 0 if none.
  std::pair<double, double> derivative(const std::string& key, size_t index) const {
    double& p = net.parameter(key, index);
    const double keep = p;
    for (double h = kFdStartStep; h >= kFdMinStep; h /= 4) {
      std::vector<bool> s_up, s_down;
      p = keep + h;
      const double up = loss(s_up);
      p = keep - h;
      const double down = loss(s_down);
      p = keep;
      if (s_up == base && s_down == base) return {(up - down) / (2 * h), h};
    }
    return {0.0, 0.0};
  }
};

struct CheckedEntry {
  std::string key;
  size_t index;
  double analytic, numeric, h;
};

// The analytic gradient of `net` on `geometry` (R drawn from `seed`) against central differences, one entry of
// each of `keys` (drawn at random within the tensor, not 0 where it can be helped). Returns the entries checked.
inline std::vector<CheckedEntry> expect_network_gradients(train::TrainableFlow4D<double>& net,
                                                          const train::SampleGeometry& geometry, uint32_t seed,
                                                          const std::vector<std::string>& keys) {
  const NetRows R = random_net_rows(Eigen::Index(geometry.pc0_count), 3, seed + 1);
  train::Flow4DCache<double> cache;
  net.forward(geometry, cache, train::Mode::Train);
  const train::ParamMap<double> grad = net.backward(cache, R);
  EXPECT_EQ(grad.size(), net.parameters().size());
  for (const auto& [key, t] : grad) EXPECT_EQ(key.find(".running_"), std::string::npos) << "not learned: " << key;

  const FiniteDifferences fd{net, geometry, R, kink_signature(net, cache)};
  std::mt19937 rng(seed + 2);
  std::vector<CheckedEntry> entries;
  for (const std::string& key : keys) {
    // An entry of gradient exactly 0 (a kernel tap no site pair uses, a channel a ReLU shuts at every site)
    // would check nothing: another is drawn, a few times.
    const std::vector<double>& g = grad.at(key).data;
    size_t index = rng() % g.size();
    for (int tries = 0; tries < 16 && g[index] == 0.0; ++tries) index = rng() % g.size();
    const auto [numeric, h] = fd.derivative(key, index);
    EXPECT_GT(h, 0.0) << key << "[" << index << "]: activations cross a kink at every step tried";
    if (h == 0.0) continue;
    entries.push_back({key, index, grad.at(key).data[index], numeric, h});
  }
  double largest = 0;
  for (const CheckedEntry& e : entries) largest = std::max(largest, std::abs(e.numeric));
  for (const CheckedEntry& e : entries) {
    const double err = std::abs(e.analytic - e.numeric) / std::max(std::abs(e.numeric), 1e-3 * largest);
    std::printf("  %-46s [%6zu] h %.1e analytic %+.9e numeric %+.9e rel %.1e\n", e.key.c_str(), e.index, e.h,
                e.analytic, e.numeric, err);
    EXPECT_LE(err, kFdTolerance) << e.key << "[" << e.index << "]";
  }
  return entries;
}

}  // namespace flow4d::test
