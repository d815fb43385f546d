#include "train/deflow_loss.h"

#include <cmath>
#include <string>
#include <vector>

#include "flow4d/error.h"

namespace flow4d::train {

namespace {

using Index = Eigen::Index;

template <class T>
bool row_finite(const Rows<T>& m, Index i) {
  return std::isfinite(m(i, 0)) && std::isfinite(m(i, 1)) && std::isfinite(m(i, 2));
}

template <class T>
void check_inputs(const Rows<T>& pred, const Rows<T>& gt, std::span<const uint8_t> valid) {
  if (pred.cols() != 3 || gt.cols() != 3) throw Error("deflow_loss: pred and gt must have 3 columns");
  if (pred.rows() != gt.rows())
    throw Error("deflow_loss: pred has " + std::to_string(pred.rows()) + " rows, gt " + std::to_string(gt.rows()));
  if (!valid.empty() && Index(valid.size()) != pred.rows())
    throw Error("deflow_loss: valid mask has " + std::to_string(valid.size()) + " entries, expected " +
                std::to_string(pred.rows()));
}

}  // namespace

template <class T>
DeflowGroup deflow_group(T gx, T gy, T gz) {
  const T speed = std::sqrt(gx * gx + gy * gy + gz * gz) / T(kDeflowSweepSeconds);
  if (speed < T(kDeflowSlowBelow)) return DeflowGroup::slow;
  if (speed > T(kDeflowFastAbove)) return DeflowGroup::fast;
  return DeflowGroup::mid;
}

template <class T>
double deflow_weight(DeflowWeighting w, T gx, T gy, T gz) {
  if (w == DeflowWeighting::metres) return 1.0;
  const double speed = std::sqrt(double(gx) * gx + double(gy) * gy + double(gz) * gz) / kDeflowSweepSeconds;
  return speed > kDeflowFastAbove ? kDeflowFastAbove / speed : 1.0;
}

template <class T>
DeflowLoss<T> deflow_loss(const Rows<T>& pred, const Rows<T>& gt, std::span<const uint8_t> valid,
                          DeflowWeighting weighting) {
  check_inputs(pred, gt, valid);
  const Index n = pred.rows();
  DeflowLoss<T> out;
  out.dpred = Rows<T>::Zero(n, 3);

  // First pass: which points count, their group and error, so the second pass knows each group's size.
  constexpr int kIgnored = -1;
  std::vector<int> group(size_t(n), kIgnored);
  std::vector<double> error(size_t(n), 0.0), weight(size_t(n), 1.0);
  std::array<double, 3> sum{};
  for (Index i = 0; i < n; ++i) {
    if (!valid.empty() && !valid[size_t(i)]) continue;
    if (!row_finite(pred, i) || !row_finite(gt, i)) continue;
    const int g = int(deflow_group(gt(i, 0), gt(i, 1), gt(i, 2)));
    const double e = double((pred.row(i) - gt.row(i)).norm());
    group[size_t(i)] = g;
    error[size_t(i)] = e;
    weight[size_t(i)] = deflow_weight(weighting, gt(i, 0), gt(i, 1), gt(i, 2));
    sum[size_t(g)] += weight[size_t(i)] * e;
    ++out.group_count[size_t(g)];
  }

  for (size_t g = 0; g < 3; ++g) {
    if (out.group_count[g] == 0) continue;  // torch's mean of nothing is NaN; deflowLoss drops it
    out.group_mean[g] = sum[g] / double(out.group_count[g]);
    out.loss += out.group_mean[g];
  }

  // d e_i / d pred_i = (pred_i - gt_i) / e_i, scaled by w_i and the 1 / n_g of the mean it entered.
  for (Index i = 0; i < n; ++i) {
    const int g = group[size_t(i)];
    if (g == kIgnored || error[size_t(i)] == 0.0) continue;  // e = 0: gradient defined as 0
    const double scale = weight[size_t(i)] / (error[size_t(i)] * double(out.group_count[size_t(g)]));
    out.dpred.row(i) = (pred.row(i) - gt.row(i)) * T(scale);
  }
  return out;
}

// float for training, double for the finite-difference tests.
#define FLOW4D_TRAIN_DEFLOW_LOSS(T)                        \
  template DeflowGroup deflow_group(T, T, T);              \
  template double deflow_weight(DeflowWeighting, T, T, T); \
  template DeflowLoss<T> deflow_loss(const Rows<T>&, const Rows<T>&, std::span<const uint8_t>, DeflowWeighting);
FLOW4D_TRAIN_DEFLOW_LOSS(float)
FLOW4D_TRAIN_DEFLOW_LOSS(double)
#undef FLOW4D_TRAIN_DEFLOW_LOSS

}  // namespace flow4d::train
