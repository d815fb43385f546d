#include "train/adam.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <utility>

#include "flow4d/error.h"

namespace flow4d::train {

namespace {

using Index = Eigen::Index;

std::string shape_of(Index rows, Index cols) { return std::to_string(rows) + " x " + std::to_string(cols); }

template <class T>
void check_same_shape(const std::string& what, const std::string& key, const Rows<T>& a, const Rows<T>& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols())
    throw Error("adam: " + what + " of '" + key + "' is " + shape_of(b.rows(), b.cols()) + ", the parameter " +
                shape_of(a.rows(), a.cols()));
}

// grads (or the saved moments) must name exactly the parameters: a missing gradient would otherwise
// leave a parameter silently frozen while its step count advanced.
template <class T, class Other>
void check_same_keys(const std::string& what, const ParamSet<T>& params, const std::map<std::string, Other>& other) {
  if (params.size() != other.size())
    throw Error("adam: " + what + " names " + std::to_string(other.size()) + " tensors, the parameters " +
                std::to_string(params.size()));
  auto o = other.begin();
  for (auto p = params.begin(); p != params.end(); ++p, ++o)
    if (p->first != o->first)
      throw Error("adam: " + what + " has '" + o->first + "' where the parameters have '" + p->first + "'");
}

// at::lerp's formula (both branches), which is how torch.optim.Adam updates m: rounding differs from
// b1 m + (1 - b1) g, so the reference evaluates what PyTorch evaluates.
template <class T>
T lerp(T start, T end, T weight) {
  return std::abs(weight) < T(0.5) ? start + weight * (end - start) : end - (end - start) * (T(1) - weight);
}

}  // namespace

template <class T>
Adam<T>::Adam(AdamOptions options) : options_(options) {
  if (!(options_.beta1 >= 0 && options_.beta1 < 1) || !(options_.beta2 >= 0 && options_.beta2 < 1))
    throw Error("adam: betas must lie in [0, 1)");
  if (!(options_.eps >= 0) || !(options_.weight_decay >= 0)) throw Error("adam: eps and weight_decay must be >= 0");
}

template <class T>
void Adam<T>::load_state(AdamState<T> state) {
  if (state.step < 0) throw Error("adam: negative step count in a saved state");
  if (state.step > 0 && state.moments.empty()) throw Error("adam: a saved state with steps but no moments");
  for (const auto& [key, mv] : state.moments)
    if (mv.m.rows() != mv.v.rows() || mv.m.cols() != mv.v.cols())
      throw Error("adam: saved m and v of '" + key + "' differ in shape");
  state_ = std::move(state);
}

template <class T>
void Adam<T>::step(ParamSet<T>& params, const ParamSet<T>& grads, double lr) {
  check_same_keys("the gradient set", params, grads);
  for (const auto& [key, p] : params) check_same_shape("the gradient", key, p, grads.at(key));
  if (state_.moments.empty())
    for (const auto& [key, p] : params)
      state_.moments[key] = {Rows<T>::Zero(p.rows(), p.cols()), Rows<T>::Zero(p.rows(), p.cols())};
  check_same_keys("the optimizer state", params, state_.moments);
  for (const auto& [key, p] : params) check_same_shape("the moment", key, p, state_.moments.at(key).m);

  ++state_.step;
  const double t = double(state_.step);
  const double step_size = lr / (1.0 - std::pow(options_.beta1, t));
  const double bias_correction2_sqrt = std::sqrt(1.0 - std::pow(options_.beta2, t));
  const T one_minus_b1 = T(1.0 - options_.beta1), b2 = T(options_.beta2), one_minus_b2 = T(1.0 - options_.beta2);
  const T decay = T(options_.weight_decay), eps = T(options_.eps);

  for (auto& [key, p] : params) {
    const Rows<T>& grad = grads.at(key);
    AdamMoments<T>& mv = state_.moments.at(key);
    for (Index i = 0; i < p.size(); ++i) {
      T& w = p.data()[i];
      T& m = mv.m.data()[i];
      T& v = mv.v.data()[i];
      const T g = decay != T(0) ? grad.data()[i] + decay * w : grad.data()[i];
      m = lerp(m, g, one_minus_b1);
      v = v * b2 + one_minus_b2 * g * g;
      const T denom = std::sqrt(v) / T(bias_correction2_sqrt) + eps;
      w = w - T(step_size) * m / denom;
    }
  }
}

template <class T>
double clip_grad_norm(ParamSet<T>& grads, double max_norm) {
  double squares = 0;
  for (const auto& [key, g] : grads)
    for (Index i = 0; i < g.size(); ++i) squares += double(g.data()[i]) * double(g.data()[i]);
  const double total = std::sqrt(squares);
  if (!std::isfinite(total)) return total;
  const double coef = max_norm / (total + 1e-6);
  if (coef < 1.0)
    for (auto& [key, g] : grads) g *= T(coef);
  return total;
}

double LrSchedule::at(int64_t step) const {
  if (step < 0 || warmup_steps < 0) throw Error("lr schedule: negative step or warm-up");
  // Checked on every call, warm-up included, so a bad schedule fails on its first step, not thousands in.
  const int64_t span = total_steps - warmup_steps;
  if (kind == Kind::cosine && span <= 0) throw Error("lr schedule: cosine needs total_steps > warmup_steps");
  if (step < warmup_steps) return lr * double(step + 1) / double(warmup_steps);
  if (kind == Kind::constant) return lr;
  const double progress = double(std::min(step - warmup_steps, span)) / double(span);
  return lr_min + (lr - lr_min) * (1.0 + std::cos(std::numbers::pi * progress)) / 2.0;
}

// float for training, double for tests that want the headroom.
template class Adam<float>;
template class Adam<double>;
template double clip_grad_norm(ParamSet<float>&, double);
template double clip_grad_norm(ParamSet<double>&, double);

}  // namespace flow4d::train
