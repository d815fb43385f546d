#include "train/network_conv_avx2.h"

#include "cpu/row_gemm.h"

namespace flow4d::train {

using Index = Eigen::Index;

bool conv_takes_avx2(const std::vector<const Rows<float>*>& xs, Index cout) {
  if (cpu::cpu_kernels() != cpu::CpuKernels::avx2 || cout % 8 != 0) return false;
  for (const Rows<float>* x : xs)
    if (x->cols() % 8 != 0) return false;
  return true;
}

namespace {
std::vector<const float*> row_pointers(const Rows<float>& m, const std::vector<Index>& rows) {
  std::vector<const float*> p(rows.size());
  for (size_t q = 0; q < rows.size(); ++q) p[q] = m.row(rows[q]).data();
  return p;
}
std::vector<float*> row_pointers(Rows<float>& m, const std::vector<Index>& rows) {
  std::vector<float*> p(rows.size());
  for (size_t q = 0; q < rows.size(); ++q) p[q] = m.row(rows[q]).data();
  return p;
}
}  // namespace

void add_gathered_products(const std::vector<const Rows<float>*>& xs, const std::vector<Index>& in,
                           const Rows<float>& w, Index w_row, const std::vector<Index>& out, Rows<float>& y) {
  if (in.empty()) return;
  const std::vector<float*> c = row_pointers(y, out);
  Index at = 0;
  for (const Rows<float>* x : xs) {
    const std::vector<const float*> a = row_pointers(*x, in);
    cpu::row_gemm_avx2(a.data(), c.data(), a.size(), w.row(w_row + at).data(), int(x->cols()), int(w.cols()));
    at += x->cols();
  }
}

void add_gathered_gradients(const std::vector<const Rows<float>*>& xs, const std::vector<Index>& in,
                            const Rows<float>& w, Index w_row, const Rows<float>& dy, const std::vector<Index>& out,
                            std::vector<Rows<float>>& dx, Rows<float>& dw) {
  if (in.empty()) return;
  const Index cout = w.cols();
  const std::vector<const float*> b = row_pointers(dy, out);
  Index at = 0;
  for (size_t j = 0; j < xs.size(); ++j) {
    const Index cj = xs[j]->cols();
    const std::vector<const float*> a = row_pointers(*xs[j], in);
    cpu::outer_sum_avx2(a.data(), b.data(), a.size(), dw.row(w_row + at).data(), int(cj), int(cout));
    const Rows<float> wt = w.middleRows(w_row + at, cj).transpose();  // cout x cj: dy rows times W_j^T
    const std::vector<float*> c = row_pointers(dx[j], in);
    cpu::row_gemm_avx2(b.data(), c.data(), b.size(), wt.data(), int(cout), int(cj));
    at += cj;
  }
}

}  // namespace flow4d::train
