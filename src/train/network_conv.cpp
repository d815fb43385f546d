#include "train/network_conv.h"

#include <omp.h>

#include <algorithm>
#include <numeric>
#include <string>
#include <type_traits>

#include "core/parallel.h"
#include "flow4d/error.h"
#include "train/network_conv_avx2.h"

namespace flow4d::train {

namespace {

using Index = Eigen::Index;

template <class T>
Index check_conv(const std::vector<const Rows<T>*>& xs, const KernelMap* map, const Rows<T>& w) {
  if (xs.empty()) throw Error("train conv: needs at least one input");
  Index cin = 0;
  for (const Rows<T>* x : xs) {
    if (x->rows() != xs[0]->rows()) throw Error("train conv: inputs differ in row count");
    cin += x->cols();
  }
  const Index K = map ? Index(map->K) : 1;
  if (w.rows() != K * cin)
    throw Error("train conv: weight has " + std::to_string(w.rows()) +
                " rows, expected K * Cin = " + std::to_string(K * cin));
  if (map) {
    if (map->table.size() != size_t(map->n_out) * map->K)
      throw Error("train conv: kernel map table has the wrong size");
    for (int32_t i : map->table)
      if (i >= xs[0]->rows()) throw Error("train conv: kernel map points past the input rows");
  }
  return cin;
}

// The (output row, input row) pairs of offset k.
struct Pairs {
  std::vector<Index> out, in;
};
Pairs pairs_of_offset(const KernelMap& m, uint32_t k) {
  Pairs p;
  for (uint32_t o = 0; o < m.n_out; ++o)
    if (const int32_t i = m.at(o, k); i >= 0) {
      p.out.push_back(Index(o));
      p.in.push_back(Index(i));
    }
  return p;
}

// Rows `rows` of concat_cols(xs), without forming the whole concatenation.
template <class T>
Rows<T> gather_concat(const std::vector<const Rows<T>*>& xs, const std::vector<Index>& rows, Index cin) {
  Rows<T> g(Index(rows.size()), cin);
  Index at = 0;
  for (const Rows<T>* x : xs) {
    for (size_t p = 0; p < rows.size(); ++p) g.row(Index(p)).segment(at, x->cols()) = x->row(rows[p]);
    at += x->cols();
  }
  return g;
}

// Sums per-thread partial results in thread order (bitwise repeatable for a fixed thread count).
template <class T>
void sum_parts(std::vector<Rows<T>>& parts, Rows<T>& into) {
  for (Rows<T>& p : parts)
    if (p.size()) into += p;
}

// The 1x1x1x1 convs are plain GEMMs over rows. They run in fixed blocks of rows under this file's own
// OpenMP loop: Eigen then keeps each GEMM on one thread (its own threading spin-waits, which costs dearly on
// shared cores), and the fixed block size makes every result independent of the thread count.
constexpr Index kRowBlock = 2048;

// Below this many multiply-adds a conv runs on one thread: a parallel region's fork and barrier cost more
// than the coarse levels' convs themselves, and far more when the cores are shared.
constexpr double kParallelWork = 2e7;
double conv_work(Index rows, Index K, Index cin, Index cout) { return double(rows) * double(K * cin) * double(cout); }

Index row_blocks(Index rows) { return (rows + kRowBlock - 1) / kRowBlock; }

// Whether this conv runs through the AVX2 kernels (network_conv_avx2.h): float convs only.
template <class T>
bool takes_avx2(const std::vector<const Rows<T>*>& xs, Index cout) {
  if constexpr (std::is_same_v<T, float>)
    return conv_takes_avx2(xs, cout);
  else
    return false;
}

std::vector<Index> row_range(Index first, Index count) {
  std::vector<Index> r(static_cast<size_t>(count));
  std::iota(r.begin(), r.end(), first);
  return r;
}

template <class T>
Rows<T> identity_forward(const std::vector<const Rows<T>*>& xs, const Rows<T>& w) {
  const Index n = xs[0]->rows();
  Rows<T> y = Rows<T>::Zero(n, w.cols());
  const bool avx2 = takes_avx2(xs, w.cols());
  core::ParallelErrors errors;
#pragma omp parallel for schedule(static) if (conv_work(n, 1, w.rows(), w.cols()) > kParallelWork)
  for (Index b = 0; b < row_blocks(n); ++b)
    errors.run([&] {
      const Index r0 = b * kRowBlock, m = std::min(kRowBlock, n - r0);
      if constexpr (std::is_same_v<T, float>)
        if (avx2) {
          const std::vector<Index> rows = row_range(r0, m);
          add_gathered_products(xs, rows, w, 0, rows, y);
          return;
        }
      Index at = 0;
      for (const Rows<T>* x : xs) {
        y.middleRows(r0, m).noalias() += x->middleRows(r0, m) * w.middleRows(at, x->cols());
        at += x->cols();
      }
    });
  errors.rethrow();
  return y;
}

}  // namespace

EigenSingleThread::EigenSingleThread() : previous_(Eigen::nbThreads()) { Eigen::setNbThreads(1); }
EigenSingleThread::~EigenSingleThread() { Eigen::setNbThreads(previous_); }

template <class T>
Rows<T> conv_multi_forward(const std::vector<const Rows<T>*>& xs, const KernelMap* map, const Rows<T>& w) {
  const Index cin = check_conv(xs, map, w);
  if (!map) return identity_forward(xs, w);
  Rows<T> y = Rows<T>::Zero(Index(map->n_out), w.cols());
  std::vector<Rows<T>> parts(static_cast<size_t>(omp_get_max_threads()));
  const bool avx2 = takes_avx2(xs, w.cols());
  core::ParallelErrors errors;  // the parts, pairs and products allocate: a bad_alloc must reach the caller
#pragma omp parallel if (conv_work(Index(map->n_out), Index(map->K), cin, w.cols()) > kParallelWork)
  {
    Rows<T>& part = parts[size_t(omp_get_thread_num())];
    errors.run([&] { part = Rows<T>::Zero(y.rows(), y.cols()); });
#pragma omp for schedule(static, 1)
    for (int k = 0; k < int(map->K); ++k)
      errors.run([&] {
        const Pairs p = pairs_of_offset(*map, uint32_t(k));
        if (p.out.empty()) return;
        if constexpr (std::is_same_v<T, float>)
          if (avx2) {
            add_gathered_products(xs, p.in, w, Index(k) * cin, p.out, part);
            return;
          }
        const Rows<T> product = gather_concat(xs, p.in, cin) * w.middleRows(Index(k) * cin, cin);
        for (size_t q = 0; q < p.out.size(); ++q) part.row(p.out[q]) += product.row(Index(q));
      });
  }
  errors.rethrow();
  sum_parts(parts, y);
  return y;
}

namespace {

// dx of every input from the gradient of the gathered concatenation: a scatter-add.
template <class T>
void scatter_concat(const Rows<T>& dg, const std::vector<Index>& rows, std::vector<Rows<T>>& dx) {
  Index at = 0;
  for (Rows<T>& d : dx) {
    for (size_t p = 0; p < rows.size(); ++p) d.row(rows[p]) += dg.row(Index(p)).segment(at, d.cols());
    at += d.cols();
  }
}

template <class T>
std::vector<Rows<T>> zeros_like(const std::vector<const Rows<T>*>& xs) {
  std::vector<Rows<T>> z;
  for (const Rows<T>* x : xs) z.push_back(Rows<T>::Zero(x->rows(), x->cols()));
  return z;
}

template <class T>
ConvMultiGrad<T> identity_backward(const std::vector<const Rows<T>*>& xs, const Rows<T>& w, const Rows<T>& dy) {
  const Index n = dy.rows(), blocks = row_blocks(n);
  ConvMultiGrad<T> g{zeros_like(xs), Rows<T>::Zero(w.rows(), w.cols())};
  std::vector<Rows<T>> dw_parts(static_cast<size_t>(blocks));  // per block, summed in block order
  const bool avx2 = takes_avx2(xs, w.cols());
  core::ParallelErrors errors;
#pragma omp parallel for schedule(static) if (conv_work(n, 1, w.rows(), w.cols()) > kParallelWork)
  for (Index b = 0; b < blocks; ++b)
    errors.run([&] {
      const Index r0 = b * kRowBlock, m = std::min(kRowBlock, n - r0);
      Rows<T>& dw = dw_parts[size_t(b)];
      if constexpr (std::is_same_v<T, float>)
        if (avx2) {
          dw.setZero(w.rows(), w.cols());
          const std::vector<Index> rows = row_range(r0, m);
          add_gathered_gradients(xs, rows, w, 0, dy, rows, g.dx, dw);
          return;
        }
      dw.resize(w.rows(), w.cols());
      Index at = 0;
      for (size_t j = 0; j < xs.size(); ++j) {
        const Index c = xs[j]->cols();
        g.dx[j].middleRows(r0, m).noalias() = dy.middleRows(r0, m) * w.middleRows(at, c).transpose();
        dw.middleRows(at, c).noalias() = xs[j]->middleRows(r0, m).transpose() * dy.middleRows(r0, m);
        at += c;
      }
    });
  errors.rethrow();
  for (const Rows<T>& dw : dw_parts) g.dw += dw;
  return g;
}

}  // namespace

template <class T>
ConvMultiGrad<T> conv_multi_backward(const std::vector<const Rows<T>*>& xs, const KernelMap* map, const Rows<T>& w,
                                     const Rows<T>& dy) {
  const Index cin = check_conv(xs, map, w);
  if (dy.rows() != (map ? Index(map->n_out) : xs[0]->rows()) || dy.cols() != w.cols())
    throw Error("train conv backward: dy does not have the output's shape");
  if (!map) return identity_backward(xs, w, dy);
  ConvMultiGrad<T> g{zeros_like(xs), Rows<T>::Zero(w.rows(), w.cols())};
  std::vector<std::vector<Rows<T>>> parts(static_cast<size_t>(omp_get_max_threads()));
  const bool avx2 = takes_avx2(xs, w.cols());
  core::ParallelErrors errors;
#pragma omp parallel if (conv_work(Index(map->n_out), Index(map->K), cin, w.cols()) > kParallelWork)
  {
    std::vector<Rows<T>>& part = parts[size_t(omp_get_thread_num())];
    errors.run([&] { part = zeros_like(xs); });
#pragma omp for schedule(static, 1)
    for (int k = 0; k < int(map->K); ++k)
      errors.run([&] {
        const Pairs p = pairs_of_offset(*map, uint32_t(k));
        if (p.out.empty()) return;  // dW[k] stays zero
        if constexpr (std::is_same_v<T, float>)
          if (avx2) {  // offsets own disjoint rows of dW
            add_gathered_gradients(xs, p.in, w, Index(k) * cin, dy, p.out, part, g.dw);
            return;
          }
        const Rows<T> xg = gather_concat(xs, p.in, cin);
        Rows<T> dyg(Index(p.out.size()), dy.cols());
        for (size_t q = 0; q < p.out.size(); ++q) dyg.row(Index(q)) = dy.row(p.out[q]);
        g.dw.middleRows(Index(k) * cin, cin).noalias() = xg.transpose() * dyg;  // offsets own disjoint rows
        scatter_concat(Rows<T>(dyg * w.middleRows(Index(k) * cin, cin).transpose()), p.in, part);
      });
  }
  errors.rethrow();
  for (std::vector<Rows<T>>& part : parts)
    for (size_t j = 0; j < part.size(); ++j) g.dx[j] += part[j];
  return g;
}

#define FLOW4D_TRAIN_NETWORK_CONV(T)                                                                                  \
  template Rows<T> conv_multi_forward(const std::vector<const Rows<T>*>&, const KernelMap*, const Rows<T>&);          \
  template ConvMultiGrad<T> conv_multi_backward(const std::vector<const Rows<T>*>&, const KernelMap*, const Rows<T>&, \
                                                const Rows<T>&);
FLOW4D_TRAIN_NETWORK_CONV(float)
FLOW4D_TRAIN_NETWORK_CONV(double)
#undef FLOW4D_TRAIN_NETWORK_CONV

}  // namespace flow4d::train
