#pragma once
// The optimizer side of a training step: torch.optim.Adam (amsgrad off), torch.nn.utils.clip_grad_norm_
// and the learning-rate schedule. Parameters travel as a named set whose names are the checkpoint keys;
// std::map keeps them sorted, which fixes the order of every sum over parameters (the clipping norm) and so
// makes a step deterministic without any further care.
#include <cstdint>
#include <map>
#include <string>

#include "train/rows.h"

namespace flow4d::train {

// Parameters, or their gradients, by checkpoint key. A vector parameter (a bias, BatchNorm's gamma) is a
// 1 x C row.
template <class T>
using ParamSet = std::map<std::string, Rows<T>>;

// PyTorch's defaults. weight_decay is Adam's L2 term (g += weight_decay * p before the moments), not
// AdamW's decoupled decay.
struct AdamOptions {
  double lr = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  double weight_decay = 0.0;
};

// The first and second moments of one parameter, each the parameter's shape.
template <class T>
struct AdamMoments {
  Rows<T> m, v;
};

// Everything Adam carries from step to step, as plain data so a checkpoint writer can store it as tensors
// (m and v per key, plus the int64 step) and a reader can hand it back bit for bit. PyTorch keeps a step
// per parameter; here every step updates every parameter, so one count serves them all.
template <class T>
struct AdamState {
  int64_t step = 0;                               // steps taken so far
  std::map<std::string, AdamMoments<T>> moments;  // empty before the first step
};

template <class T>
class Adam {
 public:
  explicit Adam(AdamOptions options = {});

  // One update of every parameter at learning rate lr (the schedule's value for this step). grads must
  // hold exactly the keys of params, each of the same shape; the moments are created (zero) on the first
  // step and checked against params on every later one. With t = step count after increment:
  //   g <- g + weight_decay * p
  //   m <- m + (1 - b1) (g - m)           (= b1 m + (1 - b1) g, in the lerp form PyTorch evaluates)
  //   v <- b2 v + (1 - b2) g^2
  //   p <- p - (lr / (1 - b1^t)) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)
  // which is p -= lr * mhat / (sqrt(vhat) + eps) with mhat = m / (1 - b1^t), vhat = v / (1 - b2^t), in
  // PyTorch's order of operations: the bias corrections and step size in double, then rounded to T.
  void step(ParamSet<T>& params, const ParamSet<T>& grads, double lr);
  void step(ParamSet<T>& params, const ParamSet<T>& grads) { step(params, grads, options_.lr); }

  const AdamOptions& options() const { return options_; }
  const AdamState<T>& state() const { return state_; }
  // Restores a saved state; the moments are checked against the parameters at the next step.
  void load_state(AdamState<T> state);

 private:
  AdamOptions options_;
  AdamState<T> state_;
};

// torch.nn.utils.clip_grad_norm_ (norm_type 2): total = sqrt(sum of every squared gradient entry) over all
// tensors; coef = max_norm / (total + 1e-6); where coef < 1 every gradient is multiplied by coef, so the
// total becomes ~max_norm. Returns the total before clipping. The squares are summed in double in key
// order. Unlike PyTorch, a non-finite total leaves the gradients as they are (PyTorch would fill them with
// NaN) so that the caller sees it in the return value and can skip the step.
template <class T>
double clip_grad_norm(ParamSet<T>& grads, double max_norm);

// The learning rate of step s = 0, 1, 2, ... (s = the number of steps already taken, AdamState::step):
//   warm-up, s < W:   lr * (s + 1) / W                     (reaches lr on the last warm-up step)
//   constant:         lr
//   cosine, s >= W:   lr_min + (lr - lr_min) * (1 + cos(pi * min(s - W, S) / S)) / 2,  S = total - W
// so the cosine is lr on its first step, (lr + lr_min) / 2 halfway and lr_min from step `total` on.
struct LrSchedule {
  enum class Kind { constant, cosine };
  Kind kind = Kind::constant;
  double lr = 1e-3;
  double lr_min = 0.0;       // cosine only
  int64_t total_steps = 0;   // cosine only: warm-up included; must exceed warmup_steps
  int64_t warmup_steps = 0;  // W; 0 = none

  double at(int64_t step) const;
};

}  // namespace flow4d::train
