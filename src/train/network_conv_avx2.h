#pragma once
// network_conv's float convs through the AVX2 kernels of cpu/row_gemm.h, on the row lists of one
// kernel offset (or of a block of rows, for the identity map): no gathered copies, no transposed products
// formed as matrices. Used where conv_takes_avx2 says so; the Eigen path stays the definition
// (tests/row_gemm_test.cpp holds this one to it in double precision).
#include <vector>

#include "train/rows.h"

namespace flow4d::train {

// The processor has the kernels (cpu::cpu_kernels() == avx2) and every input width and cout is a multiple of 8.
bool conv_takes_avx2(const std::vector<const Rows<float>*>& xs, Eigen::Index cout);

// y[out[q]] += concat_cols(xs)[in[q]] w.middleRows(w_row, Cin), for every q.
void add_gathered_products(const std::vector<const Rows<float>*>& xs, const std::vector<Eigen::Index>& in,
                           const Rows<float>& w, Eigen::Index w_row, const std::vector<Eigen::Index>& out,
                           Rows<float>& y);

// The same pairs backwards: dx[j][in[q]] += dy[out[q]] W_j^T (W_j: input j's rows of w.middleRows(w_row,
// Cin)) and dw.middleRows(w_row, Cin) += concat_cols(xs)[in]^T dy[out].
void add_gathered_gradients(const std::vector<const Rows<float>*>& xs, const std::vector<Eigen::Index>& in,
                            const Rows<float>& w, Eigen::Index w_row, const Rows<float>& dy,
                            const std::vector<Eigen::Index>& out, std::vector<Rows<float>>& dx, Rows<float>& dw);

}  // namespace flow4d::train
