#include "host_ref/sparse_conv.h"

#include "flow4d/error.h"

namespace flow4d::ref {

void apply_epilogue(RowMatrix& y, const Epilogue& epi) {
  if (epi.bias) y.rowwise() += Eigen::Map<const Eigen::RowVectorXf>(epi.bias, y.cols());
  if (epi.act == Activation::ReLU) y = y.cwiseMax(0.0f);
  if (epi.act == Activation::LeakyReLU) y = y.unaryExpr([s = epi.slope](float v) { return v >= 0 ? v : v * s; });
}

RowMatrix sparse_conv(std::span<const ConvTerm> terms, const Epilogue& epi) {
  if (terms.empty()) throw Error("sparse_conv needs at least one input");
  const uint32_t cout = terms[0].w->cout;
  const Eigen::Index n_out = terms[0].map ? terms[0].map->n_out : terms[0].x->rows();
  RowMatrix y = RowMatrix::Zero(n_out, cout);
  RowMatrix gathered, product;
  for (const ConvTerm& t : terms) {
    const ConvWeights& w = *t.w;
    if (w.cout != cout) throw Error("sparse_conv: inputs disagree on output channels");
    if (uint32_t(t.x->cols()) != w.cin) throw Error("sparse_conv: input has " + std::to_string(t.x->cols()) +
                                                    " channels, weights expect " + std::to_string(w.cin));
    if (!t.map) {  // identity map: a plain GEMM
      if (t.x->rows() != n_out || w.K != 1) throw Error("sparse_conv: identity term with mismatched rows or K");
      y.noalias() += *t.x * w.w;
      continue;
    }
    const KernelMap& m = *t.map;
    if (m.n_out != n_out || m.K != w.K) throw Error("sparse_conv: kernel map does not match weights or outputs");
    std::vector<uint32_t> outs;
    for (uint32_t k = 0; k < m.K; ++k) {
      // Gather the rows that have a neighbour through offset k, multiply once, scatter-add back.
      outs.clear();
      for (uint32_t o = 0; o < m.n_out; ++o)
        if (m.at(o, k) >= 0) outs.push_back(o);
      if (outs.empty()) continue;
      gathered.resize(outs.size(), w.cin);
      for (size_t r = 0; r < outs.size(); ++r) {
        const int32_t i = m.at(outs[r], k);
        if (i >= t.x->rows()) throw Error("sparse_conv: kernel map points past the input rows");
        gathered.row(r) = t.x->row(i);
      }
      product.noalias() = gathered * w.w.middleRows(size_t(k) * w.cin, w.cin);
      for (size_t r = 0; r < outs.size(); ++r) y.row(outs[r]) += product.row(r);
    }
  }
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
  y << a, b;
  return y;
}

}  // namespace flow4d::ref
