#include "train/grad_ops.h"

#include <string>
#include <utility>

#include "flow4d/error.h"

namespace flow4d::train {

namespace {

using Index = Eigen::Index;

// Shapes are checked on every call: a wrong gradient shape would otherwise be a silent out-of-bounds
// write, and training code composes these ops by hand.
template <class T>
void check_conv(const Rows<T>& x, const KernelMap* map, const Rows<T>& w) {
  const Index K = map ? Index(map->K) : 1;
  if (w.rows() != K * x.cols())
    throw Error("train conv: weight has " + std::to_string(w.rows()) +
                " rows, expected K * Cin = " + std::to_string(K * x.cols()));
  if (!map) return;
  if (map->table.size() != size_t(map->n_out) * map->K) throw Error("train conv: kernel map table has the wrong size");
  for (int32_t i : map->table)
    if (i >= x.rows()) throw Error("train conv: kernel map points past the input rows");
}

Index conv_rows_out(Index rows_in, const KernelMap* map) { return map ? Index(map->n_out) : rows_in; }

// The (output row, input row) pairs of offset k. Per offset a conv is a gather, one GEMM and a scatter;
// writing it that way keeps forward and backward visibly the same pairs.
std::vector<std::pair<Index, Index>> pairs_of_offset(const KernelMap& m, uint32_t k) {
  std::vector<std::pair<Index, Index>> pairs;
  for (uint32_t o = 0; o < m.n_out; ++o)
    if (const int32_t i = m.at(o, k); i >= 0) pairs.emplace_back(Index(o), Index(i));
  return pairs;
}

// y += conv(x, map, w).
template <class T>
void conv_accumulate(const Rows<T>& x, const KernelMap* map, const Rows<T>& w, Rows<T>& y) {
  if (!map) {
    y.noalias() += x * w;
    return;
  }
  const Index cin = x.cols();
  for (uint32_t k = 0; k < map->K; ++k) {
    const auto pairs = pairs_of_offset(*map, k);
    if (pairs.empty()) continue;
    Rows<T> gathered(Index(pairs.size()), cin);
    for (size_t p = 0; p < pairs.size(); ++p) gathered.row(Index(p)) = x.row(pairs[p].second);
    const Rows<T> product = gathered * w.middleRows(Index(k) * cin, cin);
    for (size_t p = 0; p < pairs.size(); ++p) y.row(pairs[p].first) += product.row(Index(p));
  }
}

}  // namespace

template <class T>
Rows<T> conv_forward(const Rows<T>& x, const KernelMap* map, const Rows<T>& w) {
  return conv_forward(std::vector<ConvTerm<T>>{{&x, map, &w}});
}

template <class T>
ConvGrad<T> conv_backward(const Rows<T>& x, const KernelMap* map, const Rows<T>& w, const Rows<T>& dy) {
  check_conv(x, map, w);
  if (dy.rows() != conv_rows_out(x.rows(), map) || dy.cols() != w.cols())
    throw Error("train conv backward: dy does not have the output's shape");
  ConvGrad<T> g{Rows<T>::Zero(x.rows(), x.cols()), Rows<T>::Zero(w.rows(), w.cols())};
  if (!map) {
    g.dx.noalias() = dy * w.transpose();
    g.dw.noalias() = x.transpose() * dy;
    return g;
  }
  const Index cin = x.cols();
  for (uint32_t k = 0; k < map->K; ++k) {
    const auto pairs = pairs_of_offset(*map, k);
    if (pairs.empty()) continue;  // dW[k] stays zero
    Rows<T> xg(Index(pairs.size()), cin), dyg(Index(pairs.size()), w.cols());
    for (size_t p = 0; p < pairs.size(); ++p) {
      xg.row(Index(p)) = x.row(pairs[p].second);
      dyg.row(Index(p)) = dy.row(pairs[p].first);
    }
    g.dw.middleRows(Index(k) * cin, cin).noalias() = xg.transpose() * dyg;
    const Rows<T> dxg = dyg * w.middleRows(Index(k) * cin, cin).transpose();
    // Scatter-add: an input row reached from several outputs (every submanifold neighbour) sums them all.
    for (size_t p = 0; p < pairs.size(); ++p) g.dx.row(pairs[p].second) += dxg.row(Index(p));
  }
  return g;
}

template <class T>
Rows<T> conv_forward(const std::vector<ConvTerm<T>>& terms) {
  if (terms.empty()) throw Error("train conv: needs at least one input");
  const Index n_out = conv_rows_out(terms[0].x->rows(), terms[0].map), cout = terms[0].w->cols();
  for (const ConvTerm<T>& t : terms) {
    check_conv(*t.x, t.map, *t.w);
    if (conv_rows_out(t.x->rows(), t.map) != n_out || t.w->cols() != cout)
      throw Error("train conv: inputs disagree on the output's shape");
  }
  Rows<T> y = Rows<T>::Zero(n_out, cout);
  for (const ConvTerm<T>& t : terms) conv_accumulate(*t.x, t.map, *t.w, y);
  return y;
}

template <class T>
std::vector<ConvGrad<T>> conv_backward(const std::vector<ConvTerm<T>>& terms, const Rows<T>& dy) {
  // A sum's terms do not interact: each sees the whole dy.
  std::vector<ConvGrad<T>> grads;
  for (const ConvTerm<T>& t : terms) grads.push_back(conv_backward(*t.x, t.map, *t.w, dy));
  return grads;
}

template <class T>
Rows<T> linear_forward(const Rows<T>& x, const Rows<T>& w, const RowVec<T>* bias) {
  if (x.cols() != w.rows()) throw Error("train linear: input channels do not match the weight");
  if (bias && bias->cols() != w.cols()) throw Error("train linear: bias size does not match the weight");
  Rows<T> y = x * w;
  if (bias) y.rowwise() += *bias;
  return y;
}

template <class T>
LinearGrad<T> linear_backward(const Rows<T>& x, const Rows<T>& w, const Rows<T>& dy) {
  if (x.cols() != w.rows() || dy.rows() != x.rows() || dy.cols() != w.cols())
    throw Error("train linear backward: shapes of x, w and dy disagree");
  return {dy * w.transpose(), x.transpose() * dy, column_sums(dy)};
}

template <class T>
Rows<T> relu_forward(const Rows<T>& x) {
  return x.unaryExpr([](T v) { return v > T(0) ? v : T(0); });
}

template <class T>
Rows<T> relu_backward(const Rows<T>& x, const Rows<T>& dy) {
  if (x.rows() != dy.rows() || x.cols() != dy.cols()) throw Error("train relu backward: x and dy differ in shape");
  return x.binaryExpr(dy, [](T v, T d) { return v > T(0) ? d : T(0); });
}

template <class T>
Rows<T> leaky_relu_forward(const Rows<T>& x, double slope) {
  return x.unaryExpr([s = T(slope)](T v) { return v > T(0) ? v : v * s; });
}

template <class T>
Rows<T> leaky_relu_backward(const Rows<T>& x, const Rows<T>& dy, double slope) {
  if (x.rows() != dy.rows() || x.cols() != dy.cols())
    throw Error("train leaky relu backward: x and dy differ in shape");
  return x.binaryExpr(dy, [s = T(slope)](T v, T d) { return v > T(0) ? d : d * s; });
}

template <class T>
Rows<T> concat_cols(const std::vector<const Rows<T>*>& parts) {
  if (parts.empty()) throw Error("train concat: needs at least one input");
  Index cols = 0;
  for (const Rows<T>* p : parts) {
    if (p->rows() != parts[0]->rows()) throw Error("train concat: inputs differ in row count");
    cols += p->cols();
  }
  Rows<T> y(parts[0]->rows(), cols);
  if (y.size() == 0) return y;  // a block of an empty matrix offsets a null pointer (UBSan)
  Index at = 0;
  for (const Rows<T>* p : parts) {
    y.middleCols(at, p->cols()) = *p;
    at += p->cols();
  }
  return y;
}

template <class T>
std::vector<Rows<T>> split_cols(const Rows<T>& dy, const std::vector<Eigen::Index>& widths) {
  Index total = 0;
  for (Index w : widths) total += w;
  if (total != dy.cols()) throw Error("train split: widths do not add up to the gradient's columns");
  std::vector<Rows<T>> parts;
  Index at = 0;
  for (Index w : widths) {
    if (dy.size() == 0) {  // as in concat_cols: no block of an empty matrix
      parts.emplace_back(dy.rows(), w);
      continue;
    }
    parts.emplace_back(dy.middleCols(at, w));
    at += w;
  }
  return parts;
}

template <class T>
Rows<T> gather(const Rows<T>& x, std::span<const int32_t> index) {
  Rows<T> y = Rows<T>::Zero(Index(index.size()), x.cols());
  for (size_t i = 0; i < index.size(); ++i) {
    if (index[i] >= x.rows()) throw Error("train gather: index past the end of the input");
    if (index[i] >= 0) y.row(Index(i)) = x.row(index[i]);
  }
  return y;
}

template <class T>
Rows<T> gather_backward(const Rows<T>& dy, std::span<const int32_t> index, Eigen::Index n_in) {
  if (dy.rows() != Index(index.size())) throw Error("train gather backward: one dy row per index expected");
  Rows<T> dx = Rows<T>::Zero(n_in, dy.cols());
  for (size_t i = 0; i < index.size(); ++i) {
    if (index[i] >= n_in) throw Error("train gather backward: index past the end of the input");
    if (index[i] >= 0) dx.row(index[i]) += dy.row(Index(i));
  }
  return dx;
}

namespace {

// Points per site; throws on a site index past n_sites.
std::vector<Index> site_counts(std::span<const int32_t> site, Index n_sites) {
  std::vector<Index> count(size_t(n_sites), 0);
  for (int32_t s : site) {
    if (s >= n_sites) throw Error("train scatter mean: site index past the number of sites");
    if (s >= 0) ++count[size_t(s)];
  }
  return count;
}

}  // namespace

template <class T>
Rows<T> scatter_mean(const Rows<T>& x, std::span<const int32_t> site, Eigen::Index n_sites) {
  if (x.rows() != Index(site.size())) throw Error("train scatter mean: one site index per row expected");
  const std::vector<Index> count = site_counts(site, n_sites);
  Rows<T> y = Rows<T>::Zero(n_sites, x.cols());
  for (size_t i = 0; i < site.size(); ++i)
    if (site[i] >= 0) y.row(site[i]) += x.row(Index(i));
  // Divide the sum rather than add pre-divided rows: segment_mean does the same, so float results agree.
  for (Index s = 0; s < n_sites; ++s)
    if (count[size_t(s)] > 0) y.row(s) /= T(count[size_t(s)]);
  return y;
}

template <class T>
Rows<T> scatter_mean_backward(const Rows<T>& dy, std::span<const int32_t> site) {
  const std::vector<Index> count = site_counts(site, dy.rows());
  Rows<T> dx = Rows<T>::Zero(Index(site.size()), dy.cols());
  for (size_t i = 0; i < site.size(); ++i)
    if (site[i] >= 0) dx.row(Index(i)) = dy.row(site[i]) / T(count[size_t(site[i])]);
  return dx;
}

// float for training, double for the finite-difference tests.
#define FLOW4D_TRAIN_GRAD_OPS(T)                                                                        \
  template Rows<T> conv_forward(const Rows<T>&, const KernelMap*, const Rows<T>&);                      \
  template ConvGrad<T> conv_backward(const Rows<T>&, const KernelMap*, const Rows<T>&, const Rows<T>&); \
  template Rows<T> conv_forward(const std::vector<ConvTerm<T>>&);                                       \
  template std::vector<ConvGrad<T>> conv_backward(const std::vector<ConvTerm<T>>&, const Rows<T>&);     \
  template Rows<T> linear_forward(const Rows<T>&, const Rows<T>&, const RowVec<T>*);                    \
  template LinearGrad<T> linear_backward(const Rows<T>&, const Rows<T>&, const Rows<T>&);               \
  template Rows<T> relu_forward(const Rows<T>&);                                                        \
  template Rows<T> relu_backward(const Rows<T>&, const Rows<T>&);                                       \
  template Rows<T> leaky_relu_forward(const Rows<T>&, double);                                          \
  template Rows<T> leaky_relu_backward(const Rows<T>&, const Rows<T>&, double);                         \
  template Rows<T> concat_cols(const std::vector<const Rows<T>*>&);                                     \
  template std::vector<Rows<T>> split_cols(const Rows<T>&, const std::vector<Eigen::Index>&);           \
  template Rows<T> gather(const Rows<T>&, std::span<const int32_t>);                                    \
  template Rows<T> gather_backward(const Rows<T>&, std::span<const int32_t>, Eigen::Index);             \
  template Rows<T> scatter_mean(const Rows<T>&, std::span<const int32_t>, Eigen::Index);                \
  template Rows<T> scatter_mean_backward(const Rows<T>&, std::span<const int32_t>);
FLOW4D_TRAIN_GRAD_OPS(float)
FLOW4D_TRAIN_GRAD_OPS(double)
#undef FLOW4D_TRAIN_GRAD_OPS

}  // namespace flow4d::train
