#pragma once
// Sparse convolution as gather -> GEMM -> scatter (docs/principles.md principle 5), and the row ops of the VFE and
// point head. Weights are [K][Cin][Cout]: offset k's matrix maps an input row to an output row.
#include <algorithm>
#include <cstdint>
#include <span>
#include <vector>

#include "core/conv_types.h"
#include "core/parallel.h"
#include "core/sparse.h"

namespace flow4d::ref {

using namespace core;

struct Epilogue {
  const float* bias = nullptr;  // Cout values, or none
  Activation act = Activation::None;
  float slope = 0.01f;                  // LeakyReLU negative slope
  const RowMatrix* residual = nullptr;  // rows added before the bias (a residual shortcut), or none
};

// One term of y = sum_j conv(x_j, W_j): map == nullptr is the identity (1x1x1x1) map.
struct ConvTerm {
  const RowMatrix* x = nullptr;
  const KernelMap* map = nullptr;
  const ConvWeights* w = nullptr;
  // The caller has checked (check_map_rows) that every entry of `map` names a row of x, so sparse_conv
  // need not scan the table again: the CPU executor checks each map once, not once per conv that reads it.
  bool map_checked = false;
};

// Output rows per block of the conv: a block of outputs stays in cache while every offset adds into it.
inline constexpr int64_t kConvBlockRows = 1024;

// block(first, rows) for each block of kConvBlockRows output rows of n_out. Blocks are independent, so
// they run in parallel and a conv's result does not depend on the thread count. What a block throws (its
// gathers allocate) is rethrown here, after the parallel loop.
template <class Block>
void for_each_row_block(Eigen::Index n_out, Block&& block) {
  constexpr Eigen::Index kBlock = kConvBlockRows;
  const Eigen::Index blocks = (n_out + kBlock - 1) / kBlock;
  ParallelErrors errors;
#pragma omp parallel for schedule(dynamic)
  for (Eigen::Index b = 0; b < blocks; ++b)
    errors.run([&] { block(b * kBlock, std::min(kBlock, n_out - b * kBlock)); });
  errors.rethrow();
}

// Throws unless every entry of `m` is below `rows_in` (the rows of the input it gathers from).
void check_map_rows(const KernelMap& m, Eigen::Index rows_in);
// Throws unless the terms agree with each other (channels, output rows, maps and weights), every map
// names rows of its input (unless map_checked), and the residual has the output's shape.
void check_conv_terms(std::span<const ConvTerm> terms, const Epilogue& epi);

// y[o] = act(sum_j sum_k W_j[k]^T x_j[map_j(o, k)] + residual[o] + bias), missing neighbours contributing
// nothing.
// Every term must produce the same number of output rows. Each row's sums run in a fixed order whatever
// the processor or the thread count (offsets in order, Eigen's products over the channels).
RowMatrix sparse_conv(std::span<const ConvTerm> terms, const Epilogue& epi = {});

// The same conv as float16 storage computes it (--precision fp16): inputs and weights rounded to float16
// (to nearest, ties to even), sums and the epilogue in float32, and the output rounded to float16 when
// `y_half` (a float32 output is not). Inputs listed in `x_float32` (by term) stay float32, as the VFE's
// output does. Bias and residual are added unrounded, as the device does.
RowMatrix sparse_conv_half_storage(std::span<const ConvTerm> terms, const Epilogue& epi, bool y_half,
                                   const std::vector<bool>& x_float32 = {});
// Every value rounded to the nearest float16 (ties to even), kept as float.
RowMatrix round_to_half(const RowMatrix& m);

// y = act(x W + bias) row by row; W is Cin x Cout.
RowMatrix linear_rows(const RowMatrix& x, const RowMatrix& w, const Epilogue& epi = {});
// y[i] = x[index[i]], a zero row where index[i] < 0.
RowMatrix gather_rows(const RowMatrix& x, std::span<const int32_t> index);
// [a | b] side by side (same row count).
RowMatrix concat_rows(const RowMatrix& a, const RowMatrix& b);

void apply_epilogue(RowMatrix& y, const Epilogue& epi);

// How far `got` is from the reference `want`: max |got - want| / max(1, max |want|), the error relative to
// the output's scale that GPU-vs-CPU checks hold to a tolerance. A NaN anywhere, or a shape mismatch, is
// infinitely wrong (a plain max would skip NaNs and let a poisoned, never-written output pass).
double relative_error(const RowMatrix& got, const RowMatrix& want);

}  // namespace flow4d::ref
