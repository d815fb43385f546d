#pragma once
// Forward and backward of the row ops the network is built from (docs/model.md §2-5): sparse conv through a
// kernel map, linear rows, ReLU / LeakyReLU, concatenation, gather and scatter-mean. This is the definition
// a GPU training path is held to, so each forward is the plain one its backward differentiates, written
// beside it; the inference forward (host_ref/sparse_conv.h) is tested equal to conv_forward so the two
// cannot drift apart.
//
// Convention for every backward: given dy = dL/dy of a scalar loss L, return dL/d(each input). Gradients
// of inputs that are data (indices, maps) are not formed.
#include <cstdint>
#include <span>
#include <vector>

#include "core/sparse.h"
#include "train/rows.h"

namespace flow4d::train {

// ---- Sparse convolution ------------------------------------------------------------------------------
// w is (K * Cin) x Cout, rows k*Cin .. k*Cin+Cin-1 being W[k] (core::ConvWeights' layout). map == nullptr is
// the identity 1x1x1x1 map (K = 1, output row o reads input row o); otherwise K = map->K and the output has
// map->n_out rows. Submanifold, pooling and inverse maps all take this one form.
template <class T>
struct ConvTerm {
  const Rows<T>* x = nullptr;
  const KernelMap* map = nullptr;
  const Rows<T>* w = nullptr;
};

template <class T>
struct ConvGrad {
  Rows<T> dx;  // same shape as x
  Rows<T> dw;  // same shape as w
};

// y[o] = sum_k W[k]^T x[map(o, k)]; a missing neighbour (-1) contributes nothing.
template <class T>
Rows<T> conv_forward(const Rows<T>& x, const KernelMap* map, const Rows<T>& w);
// dx[map(o, k)] += dy[o] W[k]^T and dW[k] += x[map(o, k)]^T dy[o], over every (o, k) with a neighbour.
template <class T>
ConvGrad<T> conv_backward(const Rows<T>& x, const KernelMap* map, const Rows<T>& w, const Rows<T>& dy);

// Several inputs summed into one output (a conv over a concatenation, split by input as
// ref::sparse_conv's ConvTerm list is). Every term must give the same number of output rows.
template <class T>
Rows<T> conv_forward(const std::vector<ConvTerm<T>>& terms);
// One ConvGrad per term, in order. Where two terms read the same tensor, its gradient is the sum of theirs.
template <class T>
std::vector<ConvGrad<T>> conv_backward(const std::vector<ConvTerm<T>>& terms, const Rows<T>& dy);

// ---- Linear rows (1x1 layers, the VFE linear, the head linears) -------------------------------------
// y = x w (+ bias), w Cin x Cout; bias == nullptr means none.
template <class T>
Rows<T> linear_forward(const Rows<T>& x, const Rows<T>& w, const RowVec<T>* bias = nullptr);

template <class T>
struct LinearGrad {
  Rows<T> dx, dw;
  RowVec<T> db;  // column sums of dy: the bias gradient, meaningful only where the layer has a bias
};
template <class T>
LinearGrad<T> linear_backward(const Rows<T>& x, const Rows<T>& w, const Rows<T>& dy);

// ---- Activations ---------------------------------------------------------------------------------------
// At exactly x = 0 both are non-differentiable; the backward follows PyTorch (threshold_backward and
// leaky_relu_backward test x > 0), so the derivative at 0 is 0 for ReLU and `slope` for LeakyReLU.
template <class T>
Rows<T> relu_forward(const Rows<T>& x);
template <class T>
Rows<T> relu_backward(const Rows<T>& x, const Rows<T>& dy);
template <class T>
Rows<T> leaky_relu_forward(const Rows<T>& x, double slope = 0.01);
template <class T>
Rows<T> leaky_relu_backward(const Rows<T>& x, const Rows<T>& dy, double slope = 0.01);

// ---- Concatenation -------------------------------------------------------------------------------------
// [parts[0] | parts[1] | ...] side by side; all parts have the same row count.
template <class T>
Rows<T> concat_cols(const std::vector<const Rows<T>*>& parts);
// The backward of concat_cols: dy cut into column blocks of the given widths, left to right.
template <class T>
std::vector<Rows<T>> split_cols(const Rows<T>& dy, const std::vector<Eigen::Index>& widths);

// ---- Gather and scatter-mean ---------------------------------------------------------------------------
// y[i] = x[index[i]], a zero row where index[i] < 0.
template <class T>
Rows<T> gather(const Rows<T>& x, std::span<const int32_t> index);
// The backward of gather: dx[index[i]] += dy[i] (a scatter-add into n_in rows; repeated indices add up).
template <class T>
Rows<T> gather_backward(const Rows<T>& dy, std::span<const int32_t> index, Eigen::Index n_in);

// Per site, the mean of the rows of its points: y[s] = sum_{i: site[i] = s} x[i] / count(s). Points with
// site -1 (dropped) join no site; a site with no points gets a zero row. Summed in ascending point index,
// which is ref::segment_mean's order too.
template <class T>
Rows<T> scatter_mean(const Rows<T>& x, std::span<const int32_t> site, Eigen::Index n_sites);
// dx[i] = dy[site[i]] / count(site[i]); zero for dropped points.
template <class T>
Rows<T> scatter_mean_backward(const Rows<T>& dy, std::span<const int32_t> site);

}  // namespace flow4d::train
