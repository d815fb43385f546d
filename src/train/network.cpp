// TrainableFlow4D's forward, backward and running statistics: model/network.cpp's walk (voxelize, levels,
// one map per step, the steps in order, the head on pc0) in training mode, and that walk reversed. Each step
// is conv -> (its own bias) -> (BatchNorm) -> (+ residual) -> activation, as the graph says.
#include "train/network.h"

#include <utility>

#include "flow4d/error.h"
#include "cpu/kernel_map.h"
#include "host_ref/point_features.h"
#include "train/network_conv.h"
#include "cpu/voxelize.h"

namespace flow4d::train {

namespace {

using Index = Eigen::Index;
constexpr double kSlope = 0.01;  // LeakyReLU of Flow4D's network (docs/model.md §3)

template <class T>
Rows<T> activate(Rows<T> z, Activation act) {
  if (act == Activation::LeakyReLU) return leaky_relu_forward(z, kSlope);
  if (act == Activation::ReLU) return relu_forward(z);
  return z;
}

// y = act(a) has a's sign where a > 0 and is 0 or negative elsewhere (ReLU, LeakyReLU with slope > 0), and
// both backwards test only `> 0`, so y stands in for a.
template <class T>
Rows<T> activate_backward(const Rows<T>& y, Rows<T> dy, Activation act) {
  if (act == Activation::LeakyReLU) return leaky_relu_backward(y, dy, kSlope);
  if (act == Activation::ReLU) return relu_backward(y, dy);
  return dy;
}

// The kernel map of every step, built once per distinct map, as model::step_maps asks an executor for them.
void build_step_maps(const model::ModelGraph& g, const std::vector<SiteSet>& levels,
                     const std::vector<Downsample>& pools, SampleGeometry& s) {
  std::map<std::pair<int, std::array<int32_t, 4>>, int> submanifold;
  std::map<int, int> pooling, inverse;
  const auto add = [&](KernelMap m) {
    s.maps.push_back(std::move(m));
    return int(s.maps.size() - 1);
  };
  for (const model::ConvStep& st : g.steps) {
    int id = -1;
    if (st.map == model::ConvStep::Map::Submanifold) {
      const auto key = std::make_pair(st.level, st.kernel.k);
      auto it = submanifold.find(key);
      id = it != submanifold.end()
               ? it->second
               : submanifold[key] = add(cpu::submanifold_map_fast(levels.at(size_t(st.level)), st.kernel));
    } else if (st.map == model::ConvStep::Map::Pool) {
      auto it = pooling.find(st.level);
      id = it != pooling.end() ? it->second : pooling[st.level] = add(pools.at(size_t(st.level - 1)).map);
    } else if (st.map == model::ConvStep::Map::Inverse) {
      auto it = inverse.find(st.level);
      id = it != inverse.end() ? it->second : inverse[st.level] = add(inverse_map(pools.at(size_t(st.level))));
    }
    s.step_map.push_back(id);
  }
}

// The pc0 points the head sees: those that reached a site.
void select_head_points(SampleGeometry& s) {
  s.pc0_site.assign(s.voxels.point_site.begin() + s.pc0_first, s.voxels.point_site.begin() + s.pc0_first + s.pc0_count);
  for (uint32_t j = 0; j < s.pc0_count; ++j) {
    if (s.pc0_site[j] < 0) continue;
    s.head_rows.push_back(int32_t(j));
    s.head_points.push_back(int32_t(s.pc0_first + j));
    s.head_sites.push_back(s.pc0_site[j]);
  }
}

}  // namespace

SampleGeometry prepare_sample(const model::ModelGraph& g, const model::ModelInput& in) {
  if (in.points.size() != g.config.num_frames())
    throw Error("the model needs " + std::to_string(g.config.num_frames()) + " frames, the input has " +
                std::to_string(in.points.size()));
  SampleGeometry s;
  std::vector<FramePoints> frames;
  for (uint32_t t = 0; t < in.points.size(); ++t) frames.push_back({in.points[t], in.to_reference[t], t});
  s.voxels = cpu::voxelize_fast(frames, g.config.voxels);
  s.features = vfe_features(s.voxels, g.config.voxels);
  std::vector<SiteSet> levels = {s.voxels.sites};
  std::vector<Downsample> pools;
  for (const KernelShape& stride : g.level_strides) {
    pools.push_back(cpu::downsample_fast(levels.back(), stride));
    levels.push_back(pools.back().out);
  }
  for (const SiteSet& l : levels) s.level_sites.push_back(uint32_t(l.size()));
  build_step_maps(g, levels, pools, s);
  s.pc0_first = in.pc0_offset();
  s.pc0_count = in.pc0_model_points();
  select_head_points(s);
  return s;
}

namespace {

const KernelMap* map_of(const SampleGeometry& s, size_t step) {
  const int id = s.step_map[step];
  return id < 0 ? nullptr : &s.maps[size_t(id)];
}

template <class T>
std::vector<const Rows<T>*> step_inputs(const model::ConvStep& st, const std::vector<Rows<T>>& slots) {
  std::vector<const Rows<T>*> xs;
  for (int i : st.inputs) xs.push_back(&slots[size_t(i)]);
  return xs;
}

// Eval-mode VFE: Linear -> BatchNorm (running statistics) -> ReLU, then the mean per site.
template <class T>
Rows<T> vfe_eval(const Rows<T>& features, const SampleGeometry& s, const VfeParams<T>& p, Rows<T>& point_feats) {
  point_feats = relu_forward(batch_norm_eval(linear_forward(features, p.w), p.bn));
  for (size_t i = 0; i < s.voxels.point_site.size(); ++i)
    if (s.voxels.point_site[i] < 0) point_feats.row(Index(i)).setZero();
  return scatter_mean(point_feats, s.voxels.point_site, Index(s.level_sites[0]));
}

template <class T>
Rows<T> head_eval(const Rows<T>& voxel_feats, const SampleGeometry& s, const Rows<T>& point_feats,
                  const HeadParams<T>& p) {
  const Rows<T> gathered = gather(voxel_feats, s.head_sites), own = gather(point_feats, s.head_points);
  const Rows<T> input = concat_cols<T>({&gathered, &own});
  const Rows<T> hidden = relu_forward(batch_norm_eval(linear_forward(input, p.w1, &p.b1), p.bn));
  return linear_forward(hidden, p.w2, &p.b2);
}

}  // namespace

template <class T>
Rows<T> TrainableFlow4D<T>::forward(const model::ModelInput& input, Flow4DCache<T>& cache, Mode mode) const {
  return forward(prepare_sample(graph_, input), cache, mode);
}

template <class T>
Rows<T> TrainableFlow4D<T>::forward(SampleGeometry geometry, Flow4DCache<T>& cache, Mode mode) const {
  const EigenSingleThread single;
  const model::ModelGraph& g = graph_;
  cache = {};
  cache.mode = mode;
  cache.geometry = std::move(geometry);
  const SampleGeometry& s = cache.geometry;
  const bool train = mode == Mode::Train;
  cache.slots.assign(g.slot_names.size(), Rows<T>());
  cache.bn.assign(g.steps.size(), BatchNormCache<T>());
  const Rows<T> features = s.features.cast<T>();
  if (train) {
    VfeOutput<T> v = vfe_forward(features, s.voxels.point_site, Index(s.level_sites[0]), params_.vfe, cache.vfe);
    cache.point_feats = std::move(v.point_feats);
    cache.slots[size_t(g.input_slot)] = std::move(v.voxel_feats);
  } else {
    cache.slots[size_t(g.input_slot)] = vfe_eval(features, s, params_.vfe, cache.point_feats);
  }
  for (size_t i = 0; i < g.steps.size(); ++i) {
    const model::ConvStep& st = g.steps[i];
    const ConvLayer<T>& c = params_.convs[i];
    Rows<T> z = conv_multi_forward(step_inputs(st, cache.slots), map_of(s, i), c.w);
    if (c.has_bias && z.rows() > 0) z.rowwise() += c.bias;  // before the batch statistics, as PyTorch adds it
    if (c.has_bn) z = train ? batch_norm_train(z, c.bn, cache.bn[i]) : batch_norm_eval(z, c.bn);
    if (st.residual >= 0) z += cache.slots[size_t(st.residual)];
    cache.slots[size_t(st.output)] = activate(std::move(z), st.act);
  }
  const Rows<T>& out = cache.slots[size_t(g.output_slot)];
  const Rows<T> r =
      train ? head_forward(out, s.head_sites, gather(cache.point_feats, s.head_points), params_.head, cache.head)
            : head_eval(out, s, cache.point_feats, params_.head);
  // One row per pc0 model point; those without a site keep a zero residual (model/network.cpp).
  return gather_backward(r, s.head_rows, Index(s.pc0_count));
}

namespace {

template <class T>
Flow4DParams<T> zero_like(const Flow4DParams<T>& p) {
  Flow4DParams<T> g = p;
  const auto zero_bn = [](BatchNorm<T>& bn) {
    bn.gamma.setZero();
    bn.beta.setZero();
    bn.running_mean.setZero();
    bn.running_var.setZero();
  };
  g.vfe.w.setZero();
  zero_bn(g.vfe.bn);
  for (ConvLayer<T>& c : g.convs) {
    c.w.setZero();
    if (c.has_bn) zero_bn(c.bn);
    if (c.has_bias) c.bias.setZero();
  }
  g.head.w1.setZero();
  g.head.b1.setZero();
  zero_bn(g.head.bn);
  g.head.w2.setZero();
  g.head.b2.setZero();
  return g;
}

template <class T>
void add_into(Rows<T>& acc, Rows<T>&& d) {
  if (acc.size() == 0)
    acc = std::move(d);
  else
    acc += d;
}

}  // namespace

template <class T>
Flow4DParams<T> TrainableFlow4D<T>::gradients(const Flow4DCache<T>& cache, const Rows<T>& d_residual) const {
  if (cache.mode != Mode::Train) throw Error("trainable network: backward needs a training-mode forward");
  const EigenSingleThread single;
  const model::ModelGraph& g = graph_;
  const SampleGeometry& s = cache.geometry;
  if (d_residual.rows() != Index(s.pc0_count) || d_residual.cols() != 3)
    throw Error("trainable network: d_residual must be N0 x 3");
  Flow4DParams<T> grad = zero_like(params_);

  const HeadGrad<T> hg = head_backward(params_.head, cache.head, gather(d_residual, s.head_rows));
  grad.head = {hg.dw1, hg.db1, grad.head.bn, hg.dw2, hg.db2};
  grad.head.bn.gamma = hg.dgamma;
  grad.head.bn.beta = hg.dbeta;

  std::vector<Rows<T>> d_slots(g.slot_names.size());
  d_slots[size_t(g.output_slot)] = hg.d_voxel_feats;
  for (size_t i = g.steps.size(); i-- > 0;) {
    const model::ConvStep& st = g.steps[i];
    const ConvLayer<T>& c = params_.convs[i];
    const Rows<T>& y = cache.slots[size_t(st.output)];
    Rows<T> dz = std::move(d_slots[size_t(st.output)]);
    if (dz.rows() != y.rows() || dz.cols() != y.cols()) dz = Rows<T>::Zero(y.rows(), y.cols());  // nothing read it
    dz = activate_backward(y, std::move(dz), st.act);
    if (st.residual >= 0) add_into(d_slots[size_t(st.residual)], Rows<T>(dz));
    if (c.has_bn) {
      BatchNormGrad<T> b = batch_norm_backward(c.bn, cache.bn[i], dz);
      grad.convs[i].bn.gamma = b.dgamma;
      grad.convs[i].bn.beta = b.dbeta;
      dz = std::move(b.dx);
    }
    // Under a training-mode BatchNorm this is ~0 (the batch mean takes the bias out), but up to rounding only:
    // it is computed as autograd computes it, not set to 0, so Adam sees what PyTorch's Adam sees.
    if (c.has_bias) grad.convs[i].bias = column_sums(dz);
    ConvMultiGrad<T> cg = conv_multi_backward(step_inputs(st, cache.slots), map_of(s, i), c.w, dz);
    if (!c.fixed) grad.convs[i].w = std::move(cg.dw);  // the model's weights: no gradient, only dx
    for (size_t j = 0; j < st.inputs.size(); ++j) add_into(d_slots[size_t(st.inputs[j])], std::move(cg.dx[j]));
  }

  // The head read pc0's own point features too: scatter them home, among all points.
  const Rows<T> d_points = gather_backward(hg.d_point_feats, s.head_points, cache.point_feats.rows());
  const Rows<T>& d_voxels = d_slots[size_t(g.input_slot)];
  const VfeGrad<T> vg = vfe_backward(params_.vfe, cache.vfe, d_voxels, &d_points);
  grad.vfe.w = vg.dw;
  grad.vfe.bn.gamma = vg.dgamma;
  grad.vfe.bn.beta = vg.dbeta;
  return grad;
}

template <class T>
void TrainableFlow4D<T>::update_running_stats(const Flow4DCache<T>& cache) {
  if (cache.mode != Mode::Train) throw Error("trainable network: running statistics need a training-mode forward");
  train::update_running_stats(params_.vfe.bn, cache.vfe.bn);
  for (size_t i = 0; i < params_.convs.size(); ++i)
    if (params_.convs[i].has_bn) train::update_running_stats(params_.convs[i].bn, cache.bn[i]);
  train::update_running_stats(params_.head.bn, cache.head.bn);
}

#define FLOW4D_TRAIN_NETWORK(T)                                                                        \
  template Rows<T> TrainableFlow4D<T>::forward(const model::ModelInput&, Flow4DCache<T>&, Mode) const; \
  template Rows<T> TrainableFlow4D<T>::forward(SampleGeometry, Flow4DCache<T>&, Mode) const;           \
  template Flow4DParams<T> TrainableFlow4D<T>::gradients(const Flow4DCache<T>&, const Rows<T>&) const; \
  template void TrainableFlow4D<T>::update_running_stats(const Flow4DCache<T>&);
FLOW4D_TRAIN_NETWORK(float)
FLOW4D_TRAIN_NETWORK(double)
#undef FLOW4D_TRAIN_NETWORK

}  // namespace flow4d::train
