#pragma once
// The two point-wise stages of Flow4D in training mode, composed from grad_ops and batch_norm: the VFE
// (docs/model.md §2: Linear(9, 16, no bias) -> BatchNorm1d(16, eps 1e-3) -> ReLU -> mean per voxel) and the
// point head (§5: concat[voxel feature, point feature] -> Linear(32, 32) -> BatchNorm1d(32, eps 1e-5) ->
// ReLU -> Linear(32, 3)). Both BatchNorms use batch statistics here; their running statistics are updated
// only by an explicit update_running_stats(params.bn, cache.bn), as in batch_norm.h.
#include <cstdint>
#include <span>
#include <vector>

#include "train/batch_norm.h"
#include "train/grad_ops.h"

namespace flow4d::train {

// ---- VFE ----------------------------------------------------------------------------------------------
template <class T>
struct VfeParams {
  Rows<T> w;        // 9 x 16 (Cin x Cout), no bias
  BatchNorm<T> bn;  // eps 1e-3
};

template <class T>
struct VfeCache {
  Eigen::Index n_points = 0, n_sites = 0;
  std::vector<int32_t> valid;       // the points that have a site, ascending
  std::vector<int32_t> valid_site;  // their sites
  Rows<T> x, z, a;                  // valid points' features, after the linear, after the BatchNorm
  BatchNormCache<T> bn;
};

template <class T>
struct VfeOutput {
  Rows<T> point_feats;  // per point (all of them), 16 channels; zero rows for dropped points
  Rows<T> voxel_feats;  // per site, the mean of its points' rows of point_feats
};

// `features` holds every point's 9 VFE features (ref::vfe_features; data, not differentiated) and
// point_site its site or -1. Dropped points are left out before the BatchNorm, so its statistics cover
// exactly the points the model sees (the authors' voxelizer removes them before the PFN layer).
template <class T>
VfeOutput<T> vfe_forward(const Rows<T>& features, std::span<const int32_t> point_site, Eigen::Index n_sites,
                         const VfeParams<T>& p, VfeCache<T>& cache);

template <class T>
struct VfeGrad {
  Rows<T> dw;
  RowVec<T> dgamma, dbeta;
};
// d_voxel_feats: dL/d voxel_feats. d_point_feats: dL/d point_feats (the head reads them too), or nullptr
// where the loss does not reach them.
template <class T>
VfeGrad<T> vfe_backward(const VfeParams<T>& p, const VfeCache<T>& cache, const Rows<T>& d_voxel_feats,
                        const Rows<T>* d_point_feats);

// ---- Point head ---------------------------------------------------------------------------------------
template <class T>
struct HeadParams {
  Rows<T> w1;       // 32 x 32 (Cin x Cout); input columns are [voxel feature (16) | point feature (16)]
  RowVec<T> b1;     // 32
  BatchNorm<T> bn;  // 32, eps 1e-5
  Rows<T> w2;       // 32 x 3
  RowVec<T> b2;     // 3
};

template <class T>
struct HeadCache {
  std::vector<int32_t> site;  // per head row: its row of voxel_feats, or -1 (a zero voxel feature)
  Eigen::Index n_voxels = 0, voxel_channels = 0, point_channels = 0;
  Rows<T> input, z, a, hidden;  // concat, after linear 1, after the BatchNorm, after the ReLU
  BatchNormCache<T> bn;
};

// One row per point: its residual flow. point_feats are those points' own VFE features (one row each);
// point_site indexes the rows of voxel_feats (the network output on pc0's time slice).
template <class T>
Rows<T> head_forward(const Rows<T>& voxel_feats, std::span<const int32_t> point_site, const Rows<T>& point_feats,
                     const HeadParams<T>& p, HeadCache<T>& cache);

template <class T>
struct HeadGrad {
  Rows<T> d_voxel_feats;  // voxel_feats' shape: points sharing a voxel add up
  Rows<T> d_point_feats;
  Rows<T> dw1, dw2;
  RowVec<T> db1, dgamma, dbeta, db2;
};
template <class T>
HeadGrad<T> head_backward(const HeadParams<T>& p, const HeadCache<T>& cache, const Rows<T>& d_flow);

}  // namespace flow4d::train
