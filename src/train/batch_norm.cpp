#include "train/batch_norm.h"

#include <cmath>
#include <string>
#include <vector>

#include "flow4d/error.h"

namespace flow4d::train {

namespace {

using Index = Eigen::Index;

template <class T>
void check_params(const BatchNorm<T>& bn, Index channels) {
  if (bn.gamma.cols() != channels || bn.beta.cols() != channels || bn.running_mean.cols() != channels ||
      bn.running_var.cols() != channels)
    throw Error("train batch norm: parameters are not sized for " + std::to_string(channels) + " channels");
}

}  // namespace

template <class T>
BatchNorm<T> BatchNorm<T>::init(Eigen::Index channels, double eps) {
  BatchNorm<T> bn;
  bn.gamma = RowVec<T>::Ones(channels);
  bn.beta = RowVec<T>::Zero(channels);
  bn.running_mean = RowVec<T>::Zero(channels);
  bn.running_var = RowVec<T>::Ones(channels);
  bn.eps = eps;
  return bn;
}

template <class T>
Rows<T> batch_norm_train(const Rows<T>& x, const BatchNorm<T>& bn, BatchNormCache<T>& cache) {
  check_params(bn, x.cols());
  const Index n = x.rows(), c = x.cols();
  if (n == 1) throw Error("train batch norm: expected more than 1 value per channel when training");
  cache = {};
  cache.n = n;
  cache.mean = RowVec<T>::Zero(c);
  cache.var = RowVec<T>::Zero(c);
  cache.inv_std = RowVec<T>::Zero(c);
  cache.xhat = Rows<T>::Zero(n, c);
  if (n == 0) return cache.xhat;
  // Statistics in double and two-pass (mean first, then squared deviations): a one-pass E[x^2] - E[x]^2
  // cancels badly when |mean| >> std, and the float path should not depend on the summation order.
  // Each channel's sums run over the rows in order, as a loop per channel would add them, but row by row,
  // all channels at once: a loop per channel reads every cache line of the row-major input once per
  // channel (6% of a 5-frame training step).
  const size_t channels = size_t(c);
  std::vector<double> sum(channels, 0.0), sq(channels, 0.0), mean(channels);
  for (Index i = 0; i < n; ++i)
    for (Index ch = 0; ch < c; ++ch) sum[size_t(ch)] += double(x(i, ch));
  for (Index ch = 0; ch < c; ++ch) mean[size_t(ch)] = sum[size_t(ch)] / double(n);
  for (Index i = 0; i < n; ++i)
    for (Index ch = 0; ch < c; ++ch) {
      const double d = double(x(i, ch)) - mean[size_t(ch)];
      sq[size_t(ch)] += d * d;
    }
  for (Index ch = 0; ch < c; ++ch) {
    const double var = sq[size_t(ch)] / double(n);
    cache.mean(ch) = T(mean[size_t(ch)]);
    cache.var(ch) = T(var);
    cache.inv_std(ch) = T(1.0 / std::sqrt(var + bn.eps));
  }
  cache.xhat = (x.rowwise() - cache.mean).array().rowwise() * cache.inv_std.array();
  return ((cache.xhat.array().rowwise() * bn.gamma.array()).rowwise() + bn.beta.array()).matrix();
}

template <class T>
void update_running_stats(BatchNorm<T>& bn, const BatchNormCache<T>& cache) {
  if (cache.n == 0) return;
  check_params(bn, cache.mean.cols());
  const T m = T(bn.momentum), unbias = T(double(cache.n) / double(cache.n - 1));
  bn.running_mean = (T(1) - m) * bn.running_mean + m * cache.mean;
  bn.running_var = (T(1) - m) * bn.running_var + m * unbias * cache.var;
}

template <class T>
BatchNormGrad<T> batch_norm_backward(const BatchNorm<T>& bn, const BatchNormCache<T>& cache, const Rows<T>& dy) {
  if (dy.rows() != cache.n || dy.cols() != cache.xhat.cols())
    throw Error("train batch norm backward: dy does not have the forward's shape");
  check_params(bn, dy.cols());
  BatchNormGrad<T> g;
  g.dbeta = column_sums(dy);
  g.dgamma = column_sums((dy.array() * cache.xhat.array()).matrix());
  g.dx = Rows<T>::Zero(dy.rows(), dy.cols());
  if (cache.n == 0) return g;
  const T inv_n = T(1) / T(cache.n);
  // The mean and variance depend on every row, hence the two correction terms besides gamma * inv_std * dy.
  const RowVec<T> mean_dy = g.dbeta * inv_n, mean_dy_xhat = g.dgamma * inv_n;
  const RowVec<T> k = bn.gamma.cwiseProduct(cache.inv_std);
  g.dx = ((dy.rowwise() - mean_dy).array() - cache.xhat.array().rowwise() * mean_dy_xhat.array()).rowwise() * k.array();
  return g;
}

template <class T>
BnAffine<T> batch_norm_fold(const BatchNorm<T>& bn) {
  const Index c = bn.gamma.cols();
  check_params(bn, c);
  BnAffine<T> a{RowVec<T>(c), RowVec<T>(c)};
  for (Index ch = 0; ch < c; ++ch) {
    const double s = double(bn.gamma(ch)) / std::sqrt(double(bn.running_var(ch)) + bn.eps);
    a.scale(ch) = T(s);
    a.shift(ch) = T(double(bn.beta(ch)) - double(bn.running_mean(ch)) * s);
  }
  return a;
}

template <class T>
Rows<T> batch_norm_eval(const Rows<T>& x, const BatchNorm<T>& bn) {
  check_params(bn, x.cols());
  const BnAffine<T> a = batch_norm_fold(bn);
  return ((x.array().rowwise() * a.scale.array()).rowwise() + a.shift.array()).matrix();
}

#define FLOW4D_TRAIN_BATCH_NORM(T)                                                                              \
  template struct BatchNorm<T>;                                                                                 \
  template Rows<T> batch_norm_train(const Rows<T>&, const BatchNorm<T>&, BatchNormCache<T>&);                   \
  template void update_running_stats(BatchNorm<T>&, const BatchNormCache<T>&);                                  \
  template BatchNormGrad<T> batch_norm_backward(const BatchNorm<T>&, const BatchNormCache<T>&, const Rows<T>&); \
  template BnAffine<T> batch_norm_fold(const BatchNorm<T>&);                                                    \
  template Rows<T> batch_norm_eval(const Rows<T>&, const BatchNorm<T>&);
FLOW4D_TRAIN_BATCH_NORM(float)
FLOW4D_TRAIN_BATCH_NORM(double)
#undef FLOW4D_TRAIN_BATCH_NORM

}  // namespace flow4d::train
