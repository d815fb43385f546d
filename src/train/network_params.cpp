// TrainableFlow4D's parameters and the checkpoint layout: loading, export, keyed access. One table
// (tensor_refs) says where each checkpoint tensor lives in Flow4DParams and how its elements are laid out,
// and every direction (load, export, gradients by key, single-element access) goes through it, so the
// layouts cannot disagree between them; the table is checked against model::model_tensor_shapes, the
// model's own list, when a network is built.
#include <map>
#include <string>
#include <utility>

#include "flow4d/error.h"
#include "cpu/heap_reuse.h"
#include "train/network.h"

namespace flow4d::train {

namespace {

using Index = Eigen::Index;

enum class Layout {
  Flat,    // the internal row-major buffer is the checkpoint's: vectors, and 1x1x1x1 convs (the quirk)
  Linear,  // checkpoint [out, in], internal in x out
  Conv,    // checkpoint [out, k0, k1, k2, (k3,) in] (Flow4D 4D, DeltaFlow 3D), internal (K * in) x out
};

template <class T>
struct TensorRef {
  std::string key;
  std::vector<int64_t> shape;  // the checkpoint's
  bool learnable = true;
  Layout layout = Layout::Flat;
  T* data = nullptr;  // the internal row-major storage
  size_t K = 1, cin = 1, cout = 1;

  size_t size() const {
    size_t n = 1;
    for (int64_t d : shape) n *= size_t(d);
    return n;
  }
  // Where checkpoint element i lives in the internal buffer.
  size_t at(size_t i) const {
    switch (layout) {
      case Layout::Flat:
        return i;
      case Layout::Linear:
        return (i % cin) * cout + i / cin;
      case Layout::Conv: {
        const size_t ci = i % cin, k = (i / cin) % K, co = i / (cin * K);
        return (k * cin + ci) * cout + co;
      }
    }
    return i;
  }
  // Calls f(checkpoint index, internal index) for every element in checkpoint order: at() without its
  // divisions, which made the copies between the layouts a sixth of a training step. Linear is Conv with K = 1.
  template <class F>
  void for_each_element(F&& f) const {
    if (layout == Layout::Flat) {
      for (size_t i = 0; i < size(); ++i) f(i, i);
      return;
    }
    size_t i = 0;
    for (size_t co = 0; co < cout; ++co)
      for (size_t k = 0; k < K; ++k)
        for (size_t ci = 0; ci < cin; ++ci) f(i++, (k * cin + ci) * cout + co);
  }
};

template <class T>
void add_vector(std::vector<TensorRef<T>>& refs, const std::string& key, RowVec<T>& v, bool learnable) {
  refs.push_back({key, {int64_t(v.cols())}, learnable, Layout::Flat, v.data()});
}

template <class T>
void add_bn(std::vector<TensorRef<T>>& refs, const std::string& prefix, BatchNorm<T>& bn) {
  add_vector(refs, prefix + ".weight", bn.gamma, true);
  add_vector(refs, prefix + ".bias", bn.beta, true);
  add_vector(refs, prefix + ".running_mean", bn.running_mean, false);
  add_vector(refs, prefix + ".running_var", bn.running_var, false);
}

template <class T>
void add_linear(std::vector<TensorRef<T>>& refs, const std::string& key, Rows<T>& w) {
  refs.push_back({key,
                  {int64_t(w.cols()), int64_t(w.rows())},
                  true,
                  Layout::Linear,
                  w.data(),
                  1,
                  size_t(w.rows()),
                  size_t(w.cols())});
}

uint32_t step_cin(const model::ModelGraph& g, const model::ConvStep& s) {
  uint32_t cin = 0;
  for (int i : s.inputs) cin += g.slot_channels[size_t(i)];
  return cin;
}

// Every checkpoint tensor and where it lives in p (which must be sized by size_params). A fixed step has none.
template <class T>
std::vector<TensorRef<T>> tensor_refs(const model::ModelGraph& g, Flow4DParams<T>& p) {
  std::vector<TensorRef<T>> refs;
  add_linear(refs, p.vfe_key + ".0.weight", p.vfe.w);
  add_bn(refs, p.vfe_key + ".1", p.vfe.bn);
  for (size_t i = 0; i < g.steps.size(); ++i) {
    const model::ConvStep& s = g.steps[i];
    ConvLayer<T>& c = p.convs[i];
    if (c.fixed) continue;
    const size_t K = size_t(s.kernel.volume()), cin = step_cin(g, s);
    // spconv reads a volume-1 kernel's [out,1,1,1,(1,)in] buffer as row-major [in][out] (docs/model.md §4),
    // which is the internal in x out matrix element for element.
    refs.push_back(
        {s.name + ".weight", c.shape, true, K == 1 ? Layout::Flat : Layout::Conv, c.w.data(), K, cin, s.cout});
    if (c.has_bias) add_vector(refs, s.name + ".bias", c.bias, true);
    if (c.has_bn) add_bn(refs, s.bn, c.bn);
  }
  add_linear(refs, p.head_key + ".0.weight", p.head.w1);
  add_vector(refs, p.head_key + ".0.bias", p.head.b1, true);
  add_bn(refs, p.head_key + ".1", p.head.bn);
  add_linear(refs, p.head_key + ".3.weight", p.head.w2);
  add_vector(refs, p.head_key + ".3.bias", p.head.b2, true);
  return refs;
}

// The read-only uses (export, gradients by key) share the table; they never write through it.
template <class T>
std::vector<TensorRef<T>> tensor_refs(const model::ModelGraph& g, const Flow4DParams<T>& p) {
  return tensor_refs(g, const_cast<Flow4DParams<T>&>(p));
}

using Shapes = std::map<std::string, std::vector<int64_t>>;

// The module whose tensors end in `suffix` (".pfn_layers.0.0.weight" -> "<vfe>.pfn_layers.0"): the model
// names its VFE and head (model/graph.cpp's add_vfe, add_head) and the layout lists them.
std::string module_ending(const Shapes& shapes, const std::string& suffix, const std::string& strip) {
  std::string found;
  for (const auto& [key, shape] : shapes)
    if (key.size() > suffix.size() && key.compare(key.size() - suffix.size(), suffix.size(), suffix) == 0) {
      if (!found.empty()) throw Error("trainable network: two modules end in '" + suffix + "'");
      found = key.substr(0, key.size() - strip.size());
    }
  if (found.empty()) throw Error("trainable network: the model has no tensor ending in '" + suffix + "'");
  return found;
}

// A fixed step's weights, the graph's per-input parts joined back into one (K * Cin) x Cout matrix.
template <class T>
Rows<T> joined_weights(const model::ConvStep& s, uint32_t cin) {
  const Index K = Index(s.kernel.volume());
  Rows<T> w = Rows<T>::Zero(K * cin, s.cout);
  Index row = 0;
  for (const core::ConvWeights& part : s.weights) {
    for (Index k = 0; k < K; ++k)
      w.middleRows(k * cin + row, part.cin) = part.w.middleRows(k * part.cin, part.cin).cast<T>();
    row += part.cin;
  }
  return w;
}

// Parameters of the graph's shapes (zero, BatchNorms in PyTorch's initial state), with the layout facts
// the checkpoint's tensor list gives: which convs have a bias, their weights' stored shapes, the VFE's and
// head's modules. A fixed step's w is already its weights.
template <class T>
Flow4DParams<T> size_params(const model::ModelGraph& g, const Shapes& shapes) {
  Flow4DParams<T> p;
  p.vfe_key = module_ending(shapes, ".pfn_layers.0.0.weight", ".0.weight");
  p.head_key = module_ending(shapes, ".PPmodel_flow.0.weight", ".0.weight");
  p.vfe.w = Rows<T>::Zero(9, 16);
  p.vfe.bn = BatchNorm<T>::init(16, 1e-3);
  for (const model::ConvStep& s : g.steps) {
    ConvLayer<T> c;
    const uint32_t cin = step_cin(g, s);
    c.fixed = s.fixed;
    c.w = c.fixed ? joined_weights<T>(s, cin) : Rows<T>::Zero(Index(s.kernel.volume()) * cin, s.cout);
    if (!c.fixed) c.shape = shapes.at(s.name + ".weight");
    c.has_bn = !s.bn.empty();
    if (c.has_bn) c.bn = BatchNorm<T>::init(s.cout, 1e-5);
    c.has_bias = !c.fixed && shapes.count(s.name + ".bias") > 0;
    if (c.has_bias) c.bias = RowVec<T>::Zero(s.cout);
    p.convs.push_back(std::move(c));
  }
  p.head.w1 = Rows<T>::Zero(32, 32);
  p.head.b1 = RowVec<T>::Zero(32);
  p.head.bn = BatchNorm<T>::init(32, 1e-5);
  p.head.w2 = Rows<T>::Zero(32, 3);
  p.head.b2 = RowVec<T>::Zero(3);
  return p;
}

// The table must be the model's layout exactly, key for key and shape for shape: a tensor the trainer did
// not place would be neither trained nor exported.
template <class T>
void check_layout(const std::vector<TensorRef<T>>& refs, const Shapes& shapes) {
  Shapes placed;
  for (const TensorRef<T>& r : refs) placed[r.key] = r.shape;
  for (const auto& [key, shape] : shapes)
    if (!placed.count(key) || placed.at(key) != shape)
      throw Error("trainable network: the model's tensor '" + key + "' has no place of its shape in the trainer");
  for (const auto& [key, shape] : placed)
    if (!shapes.count(key)) throw Error("trainable network: a tensor '" + key + "' the model does not have");
}

template <class T>
const TensorRef<T>& find_ref(const std::vector<TensorRef<T>>& refs, const std::string& key) {
  for (const TensorRef<T>& r : refs)
    if (r.key == key) return r;
  throw Error("trainable network: no checkpoint tensor '" + key + "'");
}

}  // namespace

template <class T>
TrainableFlow4D<T>::TrainableFlow4D(const model::ModelConfig& config, const core::TensorMap& weights)
    : graph_(model::build_graph(config, weights)) {  // checks every key and shape
  cpu::keep_freed_memory_for_reuse();
  const Shapes shapes = model::model_tensor_shapes(config);
  params_ = size_params<T>(graph_, shapes);
  for (model::ConvStep& s : graph_.steps) {
    if (s.fixed) continue;  // the model's own weights, also in params_
    s.weights.clear();
    s.bias.clear();
  }
  graph_.vfe_w.resize(0, 0);
  graph_.head_w1.resize(0, 0);
  graph_.head_w2.resize(0, 0);
  graph_.vfe_b.clear();
  graph_.head_b1.clear();
  graph_.head_b2.clear();
  const std::vector<TensorRef<T>> refs = tensor_refs(graph_, params_);
  check_layout(refs, shapes);
  for (const TensorRef<T>& r : refs) {
    const std::vector<float>& raw = weights.at(r.key).data;
    r.for_each_element([&](size_t i, size_t j) { r.data[j] = T(raw[i]); });
  }
}

template <class T>
core::TensorMap TrainableFlow4D<T>::export_weights() const {
  core::TensorMap out;
  for (const TensorRef<T>& r : tensor_refs(graph_, params_)) {
    core::RawTensor t{r.shape, std::vector<float>(r.size())};
    r.for_each_element([&](size_t i, size_t j) { t.data[i] = float(r.data[j]); });
    out.emplace(r.key, std::move(t));
  }
  return out;
}

template <class T>
ParamMap<T> to_checkpoint(const model::ModelGraph& graph, const Flow4DParams<T>& p) {
  ParamMap<T> out;
  for (const TensorRef<T>& r : tensor_refs(graph, p)) {
    if (!r.learnable) continue;
    ParamTensor<T> t{r.shape, std::vector<T>(r.size())};
    r.for_each_element([&](size_t i, size_t j) { t.data[i] = r.data[j]; });
    out.emplace(r.key, std::move(t));
  }
  return out;
}

template <class T>
ParamMap<T> TrainableFlow4D<T>::parameters() const {
  return to_checkpoint(graph_, params_);
}

template <class T>
void TrainableFlow4D<T>::set_parameters(const ParamMap<T>& values) {
  const std::vector<TensorRef<T>> refs = tensor_refs(graph_, params_);
  for (const auto& [key, t] : values) {
    const TensorRef<T>& r = find_ref(refs, key);
    if (!r.learnable) throw Error("trainable network: '" + key + "' is a running statistic, not a parameter");
    if (t.shape != r.shape || t.data.size() != r.size())
      throw Error("trainable network: '" + key + "' has the wrong shape");
    const std::vector<T>& from =
        t.data;  // a lambda may not capture a structured binding before C++20's P1091 (clang 15)
    r.for_each_element([&](size_t i, size_t j) { r.data[j] = from[i]; });
  }
}

template <class T>
T& TrainableFlow4D<T>::parameter(const std::string& key, size_t index) {
  const std::vector<TensorRef<T>> refs = tensor_refs(graph_, params_);
  const TensorRef<T>& r = find_ref(refs, key);
  if (index >= r.size())
    throw Error("trainable network: index " + std::to_string(index) + " past the end of '" + key + "'");
  return r.data[r.at(index)];
}

template <class T>
ParamMap<T> TrainableFlow4D<T>::backward(const Flow4DCache<T>& cache, const Rows<T>& d_residual) const {
  return to_checkpoint(graph_, gradients(cache, d_residual));
}

#define FLOW4D_TRAIN_NETWORK_PARAMS(T)                                                             \
  template ParamMap<T> to_checkpoint(const model::ModelGraph&, const Flow4DParams<T>&);            \
  template TrainableFlow4D<T>::TrainableFlow4D(const model::ModelConfig&, const core::TensorMap&); \
  template core::TensorMap TrainableFlow4D<T>::export_weights() const;                             \
  template ParamMap<T> TrainableFlow4D<T>::parameters() const;                                     \
  template void TrainableFlow4D<T>::set_parameters(const ParamMap<T>&);                            \
  template T& TrainableFlow4D<T>::parameter(const std::string&, size_t);                           \
  template ParamMap<T> TrainableFlow4D<T>::backward(const Flow4DCache<T>&, const Rows<T>&) const;
FLOW4D_TRAIN_NETWORK_PARAMS(float)
FLOW4D_TRAIN_NETWORK_PARAMS(double)
#undef FLOW4D_TRAIN_NETWORK_PARAMS

}  // namespace flow4d::train
