#include "host_ref/sparse_conv.h"

#include <algorithm>
#include <cmath>

#include "flow4d/error.h"
#include "core/half.h"

namespace flow4d::ref {

namespace {
void check_residual(const Epilogue& epi, Eigen::Index rows, Eigen::Index cols) {
  if (epi.residual && (epi.residual->rows() != rows || epi.residual->cols() != cols))
    throw Error("epilogue: the residual does not have the output's shape");
}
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
  for (Eigen::Index i = 0; i < m.size(); ++i) r.data()[i] = core::half_to_float(core::half_bits(m.data()[i]));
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
  // Nothing in this loop allocates or throws, so it needs no core::ParallelErrors.
#pragma omp parallel for reduction(+ : bad)
  for (int64_t e = 0; e < entries; ++e) bad += table[e] >= rows_in;
  if (bad) throw Error("sparse_conv: kernel map points past the input rows");
}

void check_conv_terms(std::span<const ConvTerm> terms, const Epilogue& epi) {
  if (terms.empty()) throw Error("sparse_conv needs at least one input");
  const uint32_t cout = terms[0].w->cout;
  const Eigen::Index n_out = terms[0].map ? terms[0].map->n_out : terms[0].x->rows();
  for (const ConvTerm& t : terms) {
    const ConvWeights& w = *t.w;
    if (w.cout != cout) throw Error("sparse_conv: inputs disagree on output channels");
    if (uint32_t(t.x->cols()) != w.cin)
      throw Error("sparse_conv: input has " + std::to_string(t.x->cols()) + " channels, weights expect " +
                  std::to_string(w.cin));
    if (!t.map && (t.x->rows() != n_out || w.K != 1))
      throw Error("sparse_conv: identity term with mismatched rows or K");
    if (t.map && (t.map->n_out != n_out || t.map->K != w.K))
      throw Error("sparse_conv: kernel map does not match weights or outputs");
    if (t.map && !t.map_checked) check_map_rows(*t.map, t.x->rows());
  }
  check_residual(epi, n_out, Eigen::Index(cout));
}

namespace {

// Per-block scratch, sized once per block rather than per offset (resizing would allocate every time).
struct BlockScratch {
  RowMatrix gathered, product;
  std::vector<Eigen::Index> outs;
};

// One term's contribution to output rows first .. first + rows - 1.
void add_term(const ConvTerm& t, Eigen::Index first, Eigen::Index rows, RowMatrix& y, BlockScratch& s) {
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

}  // namespace

RowMatrix sparse_conv(std::span<const ConvTerm> terms, const Epilogue& epi) {
  check_conv_terms(terms, epi);  // before the work, not after it
  const uint32_t cout = terms[0].w->cout;
  const Eigen::Index n_out = terms[0].map ? terms[0].map->n_out : terms[0].x->rows();
  RowMatrix y = RowMatrix::Zero(n_out, cout);
  for_each_row_block(n_out, [&](Eigen::Index first, Eigen::Index rows) {
    BlockScratch scratch;
    for (const ConvTerm& t : terms) add_term(t, first, rows, y, scratch);
  });
  apply_epilogue(y, epi);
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
