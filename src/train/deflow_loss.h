#pragma once
// The supervised loss Flow4D is trained with: DeFlow's speed-bucketed end-point error, as OpenSceneFlow's
// deflowLoss (src/lossfuncs). The network predicts the residual flow (flow minus the ego-motion "pose
// flow"), so both inputs here are residuals; the ground truth's residual magnitude is what buckets a point
// by speed. Each bucket is averaged on its own and the three means are summed, so the few fast points
// weigh as much as the many static ones.
#include <array>
#include <cstdint>
#include <span>

#include "train/rows.h"

namespace flow4d::train {

// Sweeps are 0.1 s apart, so |residual| / 0.1 is the point's speed in m/s.
inline constexpr double kDeflowSweepSeconds = 0.1;
// speed < 0.4 is slow, 0.4 <= speed <= 1.0 is mid, speed > 1.0 is fast (both boundaries belong to mid).
inline constexpr double kDeflowSlowBelow = 0.4;
inline constexpr double kDeflowFastAbove = 1.0;

enum class DeflowGroup : int { slow = 0, mid = 1, fast = 2 };

// How a point's error enters its group's mean. `metres`: as deflowLoss, the error in metres. `relative`
// (not in OpenSceneFlow): a point faster than kDeflowFastAbove counts its error times kDeflowFastAbove /
// its speed, i.e. its error relative to its own motion in units of the fast boundary's 0.1 m per sweep.
// The bucketed metric normalizes each class's error by its speed, so under `metres` a walker's 10 cm
// weighs what a car's 10 cm does although it is 70% of the walker's motion and 10% of the car's; slow and
// mid points (speed <= 1 m/s) keep weight 1, so the static points' share of the loss stays where it was.
enum class DeflowWeighting : int { metres = 0, relative = 1 };

// The weight a point with ground-truth residual g has under `w`.
template <class T>
double deflow_weight(DeflowWeighting w, T gx, T gy, T gz);

// The bucket of a point from its ground-truth residual (gx, gy, gz). The speed is formed in T, the tensor's
// precision as in deflowLoss; a point within an ulp of a boundary may still land on the other side of it than
// in PyTorch (its CUDA division multiplies by 1 / 0.1), which no training run can notice.
template <class T>
DeflowGroup deflow_group(T gx, T gy, T gz);

template <class T>
struct DeflowLoss {
  double loss = 0;                       // sum of the three group means; an empty group adds 0
  std::array<double, 3> group_mean{};    // per DeflowGroup, for logging; 0 where the group is empty
  std::array<int64_t, 3> group_count{};  // points that entered each group
  Rows<T> dpred;                         // dL/dpred, N x 3; zero rows for every ignored point
};

// pred and gt_residual are N x 3. valid has N entries (nonzero = use the point: non-ground, in range,
// finite ground truth) or is empty, meaning every point. A point whose pred or gt row holds a NaN or an
// infinity is ignored as well, whatever valid says.
//
// Per point e = ||pred - gt|| and its weight w (deflow_weight; 1 under `metres`);
// L = sum over groups g of (1 / n_g) sum_{i in g} w_i e_i, and so dL/dpred_i = w_i (pred_i - gt_i) / (e_i n_g). At e_i = 0 the norm has no derivative; the gradient is defined
// as 0 there, which is also what PyTorch's norm backward returns. Sums run in double in ascending point order.
template <class T>
DeflowLoss<T> deflow_loss(const Rows<T>& pred, const Rows<T>& gt_residual, std::span<const uint8_t> valid,
                          DeflowWeighting weighting = DeflowWeighting::metres);

}  // namespace flow4d::train
