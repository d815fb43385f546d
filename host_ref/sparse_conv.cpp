#include "host_ref/sparse_conv.h"

#include <algorithm>
#include <cmath>

#include "flow4d/error.h"
#include "host_ref/row_gemm.h"
#include "io/half.h"

namespace flow4d::ref {

namespace {
void check_residual(const Epilogue& epi, Eigen::Index rows, Eigen::Index cols) {
  if (epi.residual && (epi.residual->rows() != rows || epi.residual->cols() != cols))
    throw Error("epilogue: the residual does not have the output's shape");
}
// epilogue_rows_avx2 takes the activation as these codes.
static_assert(uint32_t(Activation::None) == 0 && uint32_t(Activation::ReLU) == 1 && uint32_t(Activation::LeakyReLU) == 2);
}  // namespace

void apply_epilogue(RowMatrix& y, const Epilogue& epi) {
  check_residual(epi, y.rows(), y.cols());
  if (epi.residual) y += *epi.residual;
  if (epi.bias) y.rowwise() += Eigen::Map<const Eigen::RowVectorXf>(epi.bias, y.cols());
  if (epi.act == Activation::ReLU) y = y.cwiseMax(0.0f);
  if (epi.act == Activation::LeakyReLU) y = y.unaryExpr([s = epi.slope](float v) { return v >= 0 ? v : v * s; });
}

namespace {

// y[o] += x[map(o, k)] . W[k] for the rows of one block, offsets in order.
template <int CIN, int COUT>
void accumulate_pairs(const KernelMap& m, const RowMatrix& x, const ConvWeights& w, Eigen::Index first,
                      Eigen::Index rows, RowMatrix& y) {
  using RowOut = Eigen::Matrix<float, 1, COUT>;
  static_assert(CIN % 4 == 0);
  for (Eigen::Index o = first; o < first + rows; ++o) {
    // Four partial sums over interleaved input channels: one chain of dependent adds would leave the
    // core waiting on each add's latency.
    RowOut acc[4] = {y.row(o), RowOut::Zero(), RowOut::Zero(), RowOut::Zero()};
    for (uint32_t k = 0; k < m.K; ++k) {
      const int32_t i = m.at(uint32_t(o), k);
      if (i < 0) continue;
      const float* xi = x.row(i).data();
      const float* wk = w.w.data() + size_t(k) * CIN * COUT;
      for (int ci = 0; ci < CIN; ci += 4)
        for (int j = 0; j < 4; ++j) acc[j] += xi[ci + j] * Eigen::Map<const RowOut>(wk + (ci + j) * COUT);
    }
    y.row(o) = (acc[0] + acc[1]) + (acc[2] + acc[3]);
  }
}

}  // namespace

RowMatrix round_to_half(const RowMatrix& m) {
  RowMatrix r(m.rows(), m.cols());
  for (Eigen::Index i = 0; i < m.size(); ++i) r.data()[i] = io::half_to_float(io::half_bits(m.data()[i]));
  return r;
}

RowMatrix sparse_conv_half_storage(std::span<const ConvTerm> terms, const Epilogue& epi, bool y_half,
                                   const std::vector<bool>& x_float32) {
  std::vector<RowMatrix> xs;
  std::vector<ConvWeights> ws;
  xs.reserve(terms.size());
  ws.reserve(terms.size());
  std::vector<ConvTerm> rounded;
  for (size_t j = 0; j < terms.size(); ++j) {
    const bool keep = j < x_float32.size() && x_float32[j];
    xs.push_back(keep ? *terms[j].x : round_to_half(*terms[j].x));
    ws.push_back(*terms[j].w);
    ws.back().w = round_to_half(terms[j].w->w);
    rounded.push_back({&xs.back(), terms[j].map, &ws.back()});
  }
  const RowMatrix y = sparse_conv(rounded, epi);
  return y_half ? round_to_half(y) : y;
}

void check_map_rows(const KernelMap& m, Eigen::Index rows_in) {
  const int32_t* table = m.table.data();
  const int64_t entries = int64_t(m.table.size());
  int64_t bad = 0;
#pragma omp parallel for reduction(+ : bad)
  for (int64_t e = 0; e < entries; ++e) bad += table[e] >= rows_in;
  if (bad) throw Error("sparse_conv: kernel map points past the input rows");
}

namespace {

void check_terms(std::span<const ConvTerm> terms) {
  if (terms.empty()) throw Error("sparse_conv needs at least one input");
  const uint32_t cout = terms[0].w->cout;
  const Eigen::Index n_out = terms[0].map ? terms[0].map->n_out : terms[0].x->rows();
  for (const ConvTerm& t : terms) {
    const ConvWeights& w = *t.w;
    if (w.cout != cout) throw Error("sparse_conv: inputs disagree on output channels");
    if (uint32_t(t.x->cols()) != w.cin) throw Error("sparse_conv: input has " + std::to_string(t.x->cols()) +
                                                    " channels, weights expect " + std::to_string(w.cin));
    if (!t.map && (t.x->rows() != n_out || w.K != 1)) throw Error("sparse_conv: identity term with mismatched rows or K");
    if (t.map && (t.map->n_out != n_out || t.map->K != w.K)) throw Error("sparse_conv: kernel map does not match weights or outputs");
    if (t.map && !t.map_checked) check_map_rows(*t.map, t.x->rows());
    if (t.pairs && (!t.map || t.pairs->n_out != t.map->n_out || t.pairs->K != t.map->K))
      throw Error("sparse_conv: the pair lists are not the kernel map's");
  }
}

// Per-block scratch, sized once per block rather than per offset (resizing would allocate every time).
struct BlockScratch {
  RowMatrix gathered, product;
  std::vector<Eigen::Index> outs;
  std::vector<const float*> a_rows;
  std::vector<float*> c_rows;
};

// One term's contribution to output rows first .. first + rows - 1 through Eigen's products.
void add_term_eigen(const ConvTerm& t, Eigen::Index first, Eigen::Index rows, RowMatrix& y, BlockScratch& s) {
  const ConvWeights& w = *t.w;
  if (!t.map) {  // identity map: a plain GEMM
    y.middleRows(first, rows).noalias() += t.x->middleRows(first, rows) * w.w;
    return;
  }
  const KernelMap& m = *t.map;
  // Where per-offset GEMMs would be small (16 input channels, or pooling / inverse maps in which a
  // row has only a few of its K neighbours), each (row, offset) pair is one fixed-size vector-matrix
  // product instead, which the compiler keeps in registers.
  if (w.cin == 16 || m.K <= 8) {
    const auto shape = std::make_pair(w.cin, w.cout);
    if (shape == std::make_pair(16u, 16u)) return accumulate_pairs<16, 16>(m, *t.x, w, first, rows, y);
    if (shape == std::make_pair(16u, 32u)) return accumulate_pairs<16, 32>(m, *t.x, w, first, rows, y);
    if (shape == std::make_pair(32u, 32u)) return accumulate_pairs<32, 32>(m, *t.x, w, first, rows, y);
    if (shape == std::make_pair(64u, 32u)) return accumulate_pairs<64, 32>(m, *t.x, w, first, rows, y);
    if (shape == std::make_pair(64u, 64u)) return accumulate_pairs<64, 64>(m, *t.x, w, first, rows, y);
  }
  s.gathered.resize(rows, w.cin);
  s.product.resize(rows, w.cout);
  for (uint32_t k = 0; k < m.K; ++k) {
    // Gather the rows that have a neighbour through offset k, multiply once, scatter-add back.
    s.outs.clear();
    for (Eigen::Index o = first; o < first + rows; ++o)
      if (m.at(uint32_t(o), k) >= 0) s.outs.push_back(o);
    if (s.outs.empty()) continue;
    const Eigen::Index n = Eigen::Index(s.outs.size());
    for (Eigen::Index r = 0; r < n; ++r) s.gathered.row(r) = t.x->row(m.at(uint32_t(s.outs[size_t(r)]), k));
    s.product.topRows(n).noalias() = s.gathered.topRows(n) * w.w.middleRows(Eigen::Index(k) * w.cin, w.cin);
    for (Eigen::Index r = 0; r < n; ++r) y.row(s.outs[size_t(r)]) += s.product.row(r);
  }
}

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
void add_term_avx2(const ConvTerm& t, Eigen::Index first, Eigen::Index rows, RowMatrix& y, BlockScratch& s) {
  const ConvWeights& w = *t.w;
  const int cin = int(w.cin), cout = int(w.cout);
  const uint32_t K = t.map ? t.map->K : 1;
  if (t.pairs) return add_pairs_avx2(t, t.pairs->blocks[size_t(first / kConvBlockRows)], y, s);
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
  epilogue_rows_avx2(s.c_rows.data(), s.c_rows.size(), int(y.cols()), epi.residual ? s.a_rows.data() : nullptr, epi.bias,
                     int(epi.act), epi.slope);
}

}  // namespace

RowMatrix sparse_conv(std::span<const ConvTerm> terms, const Epilogue& epi) { return sparse_conv(terms, epi, cpu_kernels()); }

RowMatrix sparse_conv(std::span<const ConvTerm> terms, const Epilogue& epi, CpuKernels kernels) {
  check_terms(terms);
  if (kernels == CpuKernels::avx2 && !avx2_fma_available()) throw Error("sparse_conv: this processor has no AVX2 with FMA");
  const uint32_t cout = terms[0].w->cout;
  const Eigen::Index n_out = terms[0].map ? terms[0].map->n_out : terms[0].x->rows();
  const bool avx2 = kernels == CpuKernels::avx2 && cout % 8 == 0;
  RowMatrix y = RowMatrix::Zero(n_out, cout);
  check_residual(epi, n_out, Eigen::Index(cout));  // before the work, not after it
  // Output rows in blocks small enough that a block of y stays in cache while all offsets add into it;
  // blocks are independent, so they run in parallel and the result does not depend on the thread count.
  constexpr Eigen::Index kBlock = kConvBlockRows;
  const Eigen::Index blocks = (n_out + kBlock - 1) / kBlock;
#pragma omp parallel for schedule(dynamic)
  for (Eigen::Index b = 0; b < blocks; ++b) {
    const Eigen::Index first = b * kBlock, rows = std::min(kBlock, n_out - first);
    BlockScratch scratch;
    for (const ConvTerm& t : terms) {
      if (avx2) add_term_avx2(t, first, rows, y, scratch);
      else add_term_eigen(t, first, rows, y, scratch);
    }
    if (avx2) epilogue_block_avx2(y, first, rows, epi, scratch);  // while the block is in cache
  }
  if (!avx2) apply_epilogue(y, epi);
  return y;
}

RowMatrix linear_rows(const RowMatrix& x, const RowMatrix& w, const Epilogue& epi) {
  if (x.cols() != w.rows()) throw Error("linear_rows: input channels do not match the weight");
  RowMatrix y = x * w;
  apply_epilogue(y, epi);
  return y;
}

RowMatrix gather_rows(const RowMatrix& x, std::span<const int32_t> index) {
  RowMatrix y = RowMatrix::Zero(index.size(), x.cols());
  for (size_t i = 0; i < index.size(); ++i) {
    if (index[i] >= x.rows()) throw Error("gather_rows: index past the end of the input");
    if (index[i] >= 0) y.row(i) = x.row(index[i]);
  }
  return y;
}

RowMatrix concat_rows(const RowMatrix& a, const RowMatrix& b) {
  if (a.rows() != b.rows()) throw Error("concat_rows: inputs differ in row count");
  RowMatrix y(a.rows(), a.cols() + b.cols());
  if (y.size() == 0) return y;  // Eigen's comma initializer offsets a null pointer for empty blocks (UBSan)
  y.leftCols(a.cols()) = a;
  y.rightCols(b.cols()) = b;
  return y;
}

double relative_error(const RowMatrix& got, const RowMatrix& want) {
  if (got.rows() != want.rows() || got.cols() != want.cols()) return INFINITY;
  double scale = 1.0, worst = 0.0;  // plain loops: GCC 12 warns spuriously on Eigen's AVX-512 maxCoeff
  for (Eigen::Index i = 0; i < want.size(); ++i) {
    const double g = got.data()[i], w = want.data()[i];
    if (std::isnan(g) || std::isnan(w)) return INFINITY;
    scale = std::max(scale, std::abs(w));
    worst = std::max(worst, std::abs(g - w));
  }
  return worst / scale;
}

}  // namespace flow4d::ref
