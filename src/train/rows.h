#pragma once
// The scalar-generic row matrices of the training definitions. Every op is written once for any T and
// built for float (training) and double (the finite-difference tests, which need the headroom: a central
// difference in float would carry more rounding error than the gradient bugs it is meant to catch).
#include <Eigen/Core>

#include "host_ref/kernel_map.h"

namespace flow4d::train {

// The training ops are the gradients of the definitions, in their vocabulary (sites, kernel shapes, maps).
using namespace ref;

// One row per site or point, channels along the row: the layout of core::RowMatrix, any scalar.
template <class T>
using Rows = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
// One value per channel (a bias, BatchNorm's gamma, beta and statistics).
template <class T>
using RowVec = Eigen::Matrix<T, 1, Eigen::Dynamic>;

// Per channel, the sum over rows. Eigen's own colwise().sum() forms a block at a null pointer when there
// are no rows (undefined behaviour that UBSan reports), and an empty batch is a case the ops must take.
template <class Derived>
RowVec<typename Derived::Scalar> column_sums(const Eigen::MatrixBase<Derived>& m) {
  if (m.rows() == 0) return RowVec<typename Derived::Scalar>::Zero(m.cols());
  return m.colwise().sum();
}

}  // namespace flow4d::train
