#pragma once
// The sparse conv of one graph step over its inputs' concatenation, forward and backward, for the trainable
// network: the same function as grad_ops' conv_forward / conv_backward on concat_cols(xs) (tested equal),
// without forming the concatenation, and with the kernel offsets shared out among OpenMP threads. Each
// thread accumulates its own output (or input gradient) and the threads' parts are summed in thread order,
// so a result is bitwise repeatable for a given thread count.
#include <vector>

#include "core/sparse.h"
#include "train/rows.h"

namespace flow4d::train {

// Eigen's own GEMM threading spin-waits between its threads, which on two shared cores made a training
// step up to 10x slower than one thread; the training code parallelises by itself (over kernel offsets and
// blocks of rows) and holds Eigen to one thread meanwhile. Eigen's thread count is process-wide: the
// previous value is restored when the guard ends.
class EigenSingleThread {
 public:
  EigenSingleThread();
  ~EigenSingleThread();
  EigenSingleThread(const EigenSingleThread&) = delete;
  EigenSingleThread& operator=(const EigenSingleThread&) = delete;

 private:
  int previous_;
};

// y = conv(concat_cols(xs), map, w); w is (K * Cin) x Cout with Cin the inputs' widths summed, map == nullptr
// the identity 1x1x1x1 map.
template <class T>
Rows<T> conv_multi_forward(const std::vector<const Rows<T>*>& xs, const KernelMap* map, const Rows<T>& w);

template <class T>
struct ConvMultiGrad {
  std::vector<Rows<T>> dx;  // one per input, its shape
  Rows<T> dw;
};
template <class T>
ConvMultiGrad<T> conv_multi_backward(const std::vector<const Rows<T>*>& xs, const KernelMap* map, const Rows<T>& w,
                                     const Rows<T>& dy);

}  // namespace flow4d::train
