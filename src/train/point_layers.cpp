#include "train/point_layers.h"

#include <utility>

#include "flow4d/error.h"

namespace flow4d::train {

template <class T>
VfeOutput<T> vfe_forward(const Rows<T>& features, std::span<const int32_t> point_site, Eigen::Index n_sites,
                         const VfeParams<T>& p, VfeCache<T>& cache) {
  if (features.rows() != Eigen::Index(point_site.size())) throw Error("train vfe: one site index per point expected");
  cache = {};
  cache.n_points = features.rows();
  cache.n_sites = n_sites;
  for (size_t i = 0; i < point_site.size(); ++i) {
    if (point_site[i] < 0) continue;
    cache.valid.push_back(int32_t(i));
    cache.valid_site.push_back(point_site[i]);
  }
  cache.x = gather(features, cache.valid);
  cache.z = linear_forward(cache.x, p.w);
  cache.a = batch_norm_train(cache.z, p.bn, cache.bn);
  const Rows<T> h = relu_forward(cache.a);
  // Back to one row per point: gather's adjoint scatters the valid rows home and leaves the rest zero.
  return {gather_backward(h, cache.valid, cache.n_points), scatter_mean(h, cache.valid_site, n_sites)};
}

template <class T>
VfeGrad<T> vfe_backward(const VfeParams<T>& p, const VfeCache<T>& cache, const Rows<T>& d_voxel_feats,
                        const Rows<T>* d_point_feats) {
  if (d_voxel_feats.rows() != cache.n_sites || d_voxel_feats.cols() != cache.a.cols())
    throw Error("train vfe backward: d_voxel_feats does not have the voxel features' shape");
  // A valid point's activation feeds both its own row of point_feats and its voxel's mean.
  Rows<T> dh = scatter_mean_backward(d_voxel_feats, cache.valid_site);
  if (d_point_feats) {
    if (d_point_feats->rows() != cache.n_points || d_point_feats->cols() != cache.a.cols())
      throw Error("train vfe backward: d_point_feats does not have the point features' shape");
    dh += gather(*d_point_feats, cache.valid);
  }
  const BatchNormGrad<T> bn = batch_norm_backward(p.bn, cache.bn, relu_backward(cache.a, dh));
  // The features are data: of the linear's gradients only dW is kept.
  return {linear_backward(cache.x, p.w, bn.dx).dw, bn.dgamma, bn.dbeta};
}

template <class T>
Rows<T> head_forward(const Rows<T>& voxel_feats, std::span<const int32_t> point_site, const Rows<T>& point_feats,
                     const HeadParams<T>& p, HeadCache<T>& cache) {
  if (point_feats.rows() != Eigen::Index(point_site.size()))
    throw Error("train head: one site index per point expected");
  cache = {};
  cache.site.assign(point_site.begin(), point_site.end());
  cache.n_voxels = voxel_feats.rows();
  cache.voxel_channels = voxel_feats.cols();
  cache.point_channels = point_feats.cols();
  const Rows<T> gathered = gather(voxel_feats, point_site);
  cache.input = concat_cols<T>({&gathered, &point_feats});
  cache.z = linear_forward(cache.input, p.w1, &p.b1);
  cache.a = batch_norm_train(cache.z, p.bn, cache.bn);
  cache.hidden = relu_forward(cache.a);
  return linear_forward(cache.hidden, p.w2, &p.b2);
}

template <class T>
HeadGrad<T> head_backward(const HeadParams<T>& p, const HeadCache<T>& cache, const Rows<T>& d_flow) {
  const LinearGrad<T> l2 = linear_backward(cache.hidden, p.w2, d_flow);
  const BatchNormGrad<T> bn = batch_norm_backward(p.bn, cache.bn, relu_backward(cache.a, l2.dx));
  // b1 comes right before a training-mode BatchNorm, which removes any per-channel shift, so db1 is zero
  // up to rounding; it is returned all the same, for the optimizer and for eval mode, where b1 matters.
  const LinearGrad<T> l1 = linear_backward(cache.input, p.w1, bn.dx);
  std::vector<Rows<T>> parts = split_cols(l1.dx, {cache.voxel_channels, cache.point_channels});
  HeadGrad<T> g;
  g.d_voxel_feats = gather_backward(parts[0], cache.site, cache.n_voxels);
  g.d_point_feats = std::move(parts[1]);
  g.dw1 = l1.dw;
  g.db1 = l1.db;
  g.dgamma = bn.dgamma;
  g.dbeta = bn.dbeta;
  g.dw2 = l2.dw;
  g.db2 = l2.db;
  return g;
}

#define FLOW4D_TRAIN_POINT_LAYERS(T)                                                                             \
  template VfeOutput<T> vfe_forward(const Rows<T>&, std::span<const int32_t>, Eigen::Index, const VfeParams<T>&, \
                                    VfeCache<T>&);                                                               \
  template VfeGrad<T> vfe_backward(const VfeParams<T>&, const VfeCache<T>&, const Rows<T>&, const Rows<T>*);     \
  template Rows<T> head_forward(const Rows<T>&, std::span<const int32_t>, const Rows<T>&, const HeadParams<T>&,  \
                                HeadCache<T>&);                                                                  \
  template HeadGrad<T> head_backward(const HeadParams<T>&, const HeadCache<T>&, const Rows<T>&);
FLOW4D_TRAIN_POINT_LAYERS(float)
FLOW4D_TRAIN_POINT_LAYERS(double)
#undef FLOW4D_TRAIN_POINT_LAYERS

}  // namespace flow4d::train
