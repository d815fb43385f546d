#include "cpu/conv.h"

#include <algorithm>

#include "flow4d/error.h"

namespace flow4d::cpu {

namespace {

// epilogue_rows_avx2 takes the activation as these codes.
static_assert(uint32_t(Activation::None) == 0 && uint32_t(Activation::ReLU) == 1 &&
              uint32_t(Activation::LeakyReLU) == 2);

// Per-block scratch, sized once per block rather than per offset (resizing would allocate every time).
struct BlockScratch {
  std::vector<const float*> a_rows;
  std::vector<float*> c_rows;
};

// add_term_avx2 for a block whose pairs are listed already (map_pairs): the same rows, offsets and order.
void add_pairs_avx2(const ConvTerm& t, const MapPairs::Block& block, RowMatrix& y, BlockScratch& s) {
  const ConvWeights& w = *t.w;
  const int cin = int(w.cin), cout = int(w.cout);
  for (uint32_t k = 0; k + 1 < block.begin.size(); ++k) {
    const uint32_t begin = block.begin[k], n = block.begin[k + 1] - begin;
    if (n == 0) continue;
    s.a_rows.resize(n);
    s.c_rows.resize(n);
    for (uint32_t j = 0; j < n; ++j) {
      s.a_rows[j] = t.x->row(block.in[begin + j]).data();
      s.c_rows[j] = y.row(block.out[begin + j]).data();
    }
    row_gemm_avx2(s.a_rows.data(), s.c_rows.data(), n, w.w.data() + size_t(k) * cin * cout, cin, cout);
  }
}

// The same through row_gemm_avx2: per offset, pointers to the rows it gathers and to the rows they add
// into, so nothing is copied.
void add_term_avx2(const ConvTerm& t, const MapPairs* pairs, Eigen::Index first, Eigen::Index rows, RowMatrix& y,
                   BlockScratch& s) {
  const ConvWeights& w = *t.w;
  const int cin = int(w.cin), cout = int(w.cout);
  const uint32_t K = t.map ? t.map->K : 1;
  if (pairs) return add_pairs_avx2(t, pairs->blocks[size_t(first / kConvBlockRows)], y, s);
  for (uint32_t k = 0; k < K; ++k) {
    s.a_rows.clear();
    s.c_rows.clear();
    for (Eigen::Index o = first; o < first + rows; ++o) {
      const int32_t i = t.map ? t.map->at(uint32_t(o), k) : int32_t(o);
      if (i < 0) continue;
      s.a_rows.push_back(t.x->row(i).data());
      s.c_rows.push_back(y.row(o).data());
    }
    if (!s.a_rows.empty())
      row_gemm_avx2(s.a_rows.data(), s.c_rows.data(), s.a_rows.size(), w.w.data() + size_t(k) * cin * cout, cin, cout);
  }
}

// apply_epilogue on one block of rows, through epilogue_rows_avx2 (the same bits).
void epilogue_block_avx2(RowMatrix& y, Eigen::Index first, Eigen::Index rows, const Epilogue& epi, BlockScratch& s) {
  if (!epi.residual && !epi.bias && epi.act == Activation::None) return;
  s.c_rows.clear();
  s.a_rows.clear();
  for (Eigen::Index o = first; o < first + rows; ++o) {
    s.c_rows.push_back(y.row(o).data());
    if (epi.residual) s.a_rows.push_back(epi.residual->row(o).data());
  }
  epilogue_rows_avx2(s.c_rows.data(), s.c_rows.size(), int(y.cols()), epi.residual ? s.a_rows.data() : nullptr,
                     epi.bias, int(epi.act), epi.slope);
}

}  // namespace

RowMatrix sparse_conv(std::span<const ConvTerm> terms, const Epilogue& epi, CpuKernels kernels,
                      std::span<const MapPairs* const> pairs) {
  ref::check_conv_terms(terms, epi);
  if (!pairs.empty() && pairs.size() != terms.size()) throw Error("sparse_conv: one pair list (or none) per term");
  for (size_t j = 0; j < pairs.size(); ++j) {
    const KernelMap* m = terms[j].map;
    if (pairs[j] && (!m || pairs[j]->n_out != m->n_out || pairs[j]->K != m->K))
      throw Error("sparse_conv: the pair lists are not the kernel map's");
  }
  if (kernels == CpuKernels::avx2 && !avx2_fma_available())
    throw Error("sparse_conv: this processor has no AVX2 with FMA");
  const uint32_t cout = terms[0].w->cout;
  if (kernels != CpuKernels::avx2 || cout % 8 != 0) return ref::sparse_conv(terms, epi);
  const Eigen::Index n_out = terms[0].map ? terms[0].map->n_out : terms[0].x->rows();
  RowMatrix y = RowMatrix::Zero(n_out, cout);
  // The definition's blocks of output rows, each finished (epilogue included) while it is in cache.
  for_each_row_block(n_out, [&](Eigen::Index first, Eigen::Index rows) {
    BlockScratch scratch;
    for (size_t j = 0; j < terms.size(); ++j)
      add_term_avx2(terms[j], pairs.empty() ? nullptr : pairs[j], first, rows, y, scratch);
    epilogue_block_avx2(y, first, rows, epi, scratch);
  });
  return y;
}

}  // namespace flow4d::cpu
