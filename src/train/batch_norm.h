#pragma once
// BatchNorm1d over rows (docs/model.md §2-5): training mode with batch statistics and PyTorch's running
// statistics, eval mode from the running statistics, and the fold into (scale, shift) that the inference
// graph multiplies into the preceding conv (src/model/graph.cpp).
#include <Eigen/Core>

#include "train/rows.h"

namespace flow4d::train {

// One BatchNorm1d over `channels` columns. eps: 1e-3 for the VFE, 1e-5 everywhere else (§2, §3, §5).
template <class T>
struct BatchNorm {
  RowVec<T> gamma, beta, running_mean, running_var;
  double eps = 1e-5;
  double momentum = 0.1;  // PyTorch's default; momentum = None (a cumulative average) is not modelled
  // PyTorch's initial state: gamma 1, beta 0, running mean 0, running variance 1.
  static BatchNorm init(Eigen::Index channels, double eps = 1e-5);
};

// What the training forward leaves for the backward and for the running statistics.
template <class T>
struct BatchNormCache {
  Eigen::Index n = 0;  // rows in the batch
  RowVec<T> mean;      // batch mean
  RowVec<T> var;       // biased batch variance (divided by n): the one that normalises
  RowVec<T> inv_std;   // 1 / sqrt(var + eps)
  Rows<T> xhat;        // (x - mean) * inv_std
};

// Training mode: y = (x - mean) / sqrt(var + eps) * gamma + beta with the batch's own statistics (computed
// in double whatever T, two-pass). Pure: the running statistics are left alone, so a forward can be
// evaluated again (finite differences, recomputation) without counting the batch twice; call
// update_running_stats once per real step. Zero rows give zero rows; one row throws, as PyTorch does
// ("expected more than 1 value per channel"), because its unbiased variance is undefined.
template <class T>
Rows<T> batch_norm_train(const Rows<T>& x, const BatchNorm<T>& bn, BatchNormCache<T>& cache);

// running = (1 - momentum) * running + momentum * batch, the variance taken UNBIASED (times n / (n - 1))
// as PyTorch does, although the forward normalised with the biased one. An empty batch changes nothing.
template <class T>
void update_running_stats(BatchNorm<T>& bn, const BatchNormCache<T>& cache);

template <class T>
struct BatchNormGrad {
  Rows<T> dx;
  RowVec<T> dgamma, dbeta;
};
// The backward of batch_norm_train, the batch statistics being functions of x:
// dx = gamma * inv_std * (dy - mean(dy) - xhat * mean(dy * xhat)), dgamma = sum(dy * xhat), dbeta = sum(dy).
template <class T>
BatchNormGrad<T> batch_norm_backward(const BatchNorm<T>& bn, const BatchNormCache<T>& cache, const Rows<T>& dy);

// y = x * scale + shift, the eval-mode affine map.
template <class T>
struct BnAffine {
  RowVec<T> scale, shift;
};
// scale = gamma / sqrt(running_var + eps), shift = beta - running_mean * scale, formed in double and rounded
// to T once: for float exactly the values graph.cpp's bn() folds into the engine's weights.
template <class T>
BnAffine<T> batch_norm_fold(const BatchNorm<T>& bn);
// Eval mode, defined through the fold so that it is the very map the inference engine applies.
template <class T>
Rows<T> batch_norm_eval(const Rows<T>& x, const BatchNorm<T>& bn);

}  // namespace flow4d::train
