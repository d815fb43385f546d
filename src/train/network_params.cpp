// TrainableFlow4D's parameters and the checkpoint layout: loading, export, keyed access. One table
// (tensor_refs) says where each checkpoint tensor lives in Flow4DParams and how its elements are laid out,
// and every direction (load, export, gradients by key, single-element access) goes through it, so the
// layouts cannot disagree between them.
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
  Conv,    // checkpoint [out, k0, k1, k2, k3, in], internal (K * in) x out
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

const char* const kVfe = "embedder_4D.feature_net.pfn_layers.0";
const char* const kHead = "pointhead_3D.PPmodel_flow";

// Every checkpoint tensor and where it lives in p (which must be sized by size_params).
template <class T>
std::vector<TensorRef<T>> tensor_refs(const model::ModelGraph& g, Flow4DParams<T>& p) {
  std::vector<TensorRef<T>> refs;
  add_linear(refs, std::string(kVfe) + ".0.weight", p.vfe.w);
  add_bn(refs, std::string(kVfe) + ".1", p.vfe.bn);
  for (size_t i = 0; i < g.steps.size(); ++i) {
    const model::ConvStep& s = g.steps[i];
    const size_t K = size_t(s.kernel.volume()), cin = step_cin(g, s);
    const std::vector<int64_t> shape = {s.cout,        s.kernel.k[0], s.kernel.k[1],
                                        s.kernel.k[2], s.kernel.k[3], int64_t(cin)};
    // spconv reads a volume-1 kernel's [out,1,1,1,1,in] buffer as row-major [in][out] (docs/model.md §4),
    // which is the internal in x out matrix element for element.
    refs.push_back(
        {s.name + ".weight", shape, true, K == 1 ? Layout::Flat : Layout::Conv, p.convs[i].w.data(), K, cin, s.cout});
    if (p.convs[i].has_bn) add_bn(refs, s.bn, p.convs[i].bn);
  }
  add_linear(refs, std::string(kHead) + ".0.weight", p.head.w1);
  add_vector(refs, std::string(kHead) + ".0.bias", p.head.b1, true);
  add_bn(refs, std::string(kHead) + ".1", p.head.bn);
  add_linear(refs, std::string(kHead) + ".3.weight", p.head.w2);
  add_vector(refs, std::string(kHead) + ".3.bias", p.head.b2, true);
  return refs;
}

// The read-only uses (export, gradients by key) share the table; they never write through it.
template <class T>
std::vector<TensorRef<T>> tensor_refs(const model::ModelGraph& g, const Flow4DParams<T>& p) {
  return tensor_refs(g, const_cast<Flow4DParams<T>&>(p));
}

template <class T>
Flow4DParams<T> size_params(const model::ModelGraph& g) {
  Flow4DParams<T> p;
  p.vfe.w = Rows<T>::Zero(9, 16);
  p.vfe.bn = BatchNorm<T>::init(16, 1e-3);
  for (const model::ConvStep& s : g.steps) {
    ConvLayer<T> c;
    c.w = Rows<T>::Zero(Index(s.kernel.volume()) * step_cin(g, s), s.cout);
    c.has_bn = !s.bn.empty();
    if (c.has_bn) c.bn = BatchNorm<T>::init(s.cout, 1e-5);
    p.convs.push_back(std::move(c));
  }
  p.head.w1 = Rows<T>::Zero(32, 32);
  p.head.b1 = RowVec<T>::Zero(32);
  p.head.bn = BatchNorm<T>::init(32, 1e-5);
  p.head.w2 = Rows<T>::Zero(32, 3);
  p.head.b2 = RowVec<T>::Zero(3);
  return p;
}

template <class T>
const TensorRef<T>& find_ref(const std::vector<TensorRef<T>>& refs, const std::string& key) {
  for (const TensorRef<T>& r : refs)
    if (r.key == key) return r;
  throw Error("trainable Flow4D: no checkpoint tensor '" + key + "'");
}

}  // namespace

namespace {

const model::ModelConfig& trainable(const model::ModelConfig& config) {
  if (config.is_deltaflow())
    throw Error(
        "training: the CPU trainer trains Flow4D models; DeltaFlow runs (infer, eval, submit) but does not "
        "train here yet");
  return config;
}

}  // namespace

template <class T>
TrainableFlow4D<T>::TrainableFlow4D(const model::ModelConfig& config, const core::TensorMap& weights)
    : graph_(model::build_flow4d_graph(trainable(config), weights)) {  // checks every key and shape
  cpu::keep_freed_memory_for_reuse();
  for (model::ConvStep& s : graph_.steps) {
    s.weights.clear();
    s.bias.clear();
  }
  graph_.vfe_w.resize(0, 0);
  graph_.head_w1.resize(0, 0);
  graph_.head_w2.resize(0, 0);
  graph_.vfe_b.clear();
  graph_.head_b1.clear();
  graph_.head_b2.clear();
  params_ = size_params<T>(graph_);
  for (const TensorRef<T>& r : tensor_refs(graph_, params_)) {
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
    if (!r.learnable) throw Error("trainable Flow4D: '" + key + "' is a running statistic, not a parameter");
    if (t.shape != r.shape || t.data.size() != r.size())
      throw Error("trainable Flow4D: '" + key + "' has the wrong shape");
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
    throw Error("trainable Flow4D: index " + std::to_string(index) + " past the end of '" + key + "'");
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
