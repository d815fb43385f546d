#include "model/graph_builder.h"

#include <cmath>

#include "flow4d/error.h"

namespace flow4d::model {

std::vector<int64_t> conv_shape(uint32_t out, const KernelShape& k, uint32_t in, bool three_d) {
  if (three_d) {
    if (k.k[3] != 1) throw Error("model layout: a 3D model's kernel has a time extent");
    return {out, k.k[0], k.k[1], k.k[2], in};
  }
  return {out, k.k[0], k.k[1], k.k[2], k.k[3], in};
}

std::string shape_str(const std::vector<int64_t>& s) {
  std::string out = "[";
  for (size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + "]";
}

GraphBuilder::GraphBuilder(const ModelConfig& config, const TensorMap* weights) : w_(weights) { g_.config = config; }

int GraphBuilder::slot(const std::string& name, uint32_t channels, int level) {
  g_.slot_names.push_back(name);
  g_.slot_channels.push_back(channels);
  g_.slot_levels.push_back(level);
  return int(g_.slot_names.size() - 1);
}

uint32_t GraphBuilder::channels(const std::vector<int>& slots) const {
  uint32_t c = 0;
  for (int s : slots) c += g_.slot_channels[size_t(s)];
  return c;
}

const RawTensor* GraphBuilder::tensor(const std::string& key, const std::vector<int64_t>& shape) {
  if (!shapes_.emplace(key, shape).second) throw Error("model layout: tensor '" + key + "' declared twice");
  if (!w_) return nullptr;
  auto it = w_->find(key);
  if (it == w_->end()) throw Error("weights: missing tensor '" + key + "'");
  const RawTensor& t = it->second;
  if (t.shape != shape)
    throw Error("weights: '" + key + "' has shape " + shape_str(t.shape) + ", expected " + shape_str(shape));
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  if (size_t(n) != t.data.size())
    throw Error("weights: '" + key + "' holds " + std::to_string(t.data.size()) + " values for shape " +
                shape_str(shape));
  used_.insert(key);
  return &t;
}

void GraphBuilder::batch_norm(const std::string& prefix, size_t n, double eps, std::vector<float>& scale,
                              std::vector<float>& shift) {
  batch_norms_.insert(prefix);
  const std::vector<int64_t> shape = {int64_t(n)};
  const RawTensor* gamma = tensor(prefix + ".weight", shape);
  const RawTensor* beta = tensor(prefix + ".bias", shape);
  const RawTensor* mean = tensor(prefix + ".running_mean", shape);
  const RawTensor* var = tensor(prefix + ".running_var", shape);
  scale.assign(n, 1.0f);
  shift.assign(n, 0.0f);
  if (!gamma) return;
  for (size_t c = 0; c < n; ++c) {
    const double s = double(gamma->data[c]) / std::sqrt(double(var->data[c]) + eps);
    scale[c] = float(s);
    shift[c] = float(double(beta->data[c]) - double(mean->data[c]) * s);
  }
}

void GraphBuilder::linear(const std::string& key, int64_t out, int64_t in, RowMatrix& w, std::vector<float>& b) {
  const RawTensor* wt = tensor(key + ".weight", {out, in});
  const RawTensor* bt = tensor(key + ".bias", {out});
  w = RowMatrix::Zero(in, out);
  b.assign(size_t(out), 0.0f);
  if (!wt) return;
  for (int64_t i = 0; i < in; ++i)
    for (int64_t o = 0; o < out; ++o) w(i, o) = wt->data[size_t(o * in + i)];
  b = bt->data;
}

ConvStep GraphBuilder::start_step(const Conv& c) const {
  ConvStep s;
  s.name = c.name;
  s.bn = c.bn;
  s.map = c.map;
  s.kernel = c.map == ConvStep::Map::Identity ? KernelShape{} : c.kernel;
  s.level = c.level;
  s.inputs = c.inputs;
  s.cout = c.cout;
  s.residual = c.residual;
  if (c.residual >= 0 && g_.slot_channels[size_t(c.residual)] != c.cout)
    throw Error("model layout: '" + c.name + "' adds a slot of another width");
  return s;
}

int GraphBuilder::conv(const Conv& c) {
  ConvStep s = start_step(c);
  const uint32_t cin = channels(c.inputs);
  const RawTensor* raw = tensor(c.name + ".weight", conv_shape(c.cout, s.kernel, cin, g_.config.is_deltaflow()));
  const RawTensor* bias = c.bias ? tensor(c.name + ".bias", {int64_t(c.cout)}) : nullptr;
  const uint32_t K = uint32_t(s.kernel.volume());
  ConvWeights full(K, cin, c.cout);
  for (uint32_t k = 0; raw && k < K; ++k)
    for (uint32_t ci = 0; ci < cin; ++ci)
      for (uint32_t co = 0; co < c.cout; ++co) {
        // spconv computes a kernel of volume 1 as features @ weight.view(in, out): the stored
        // [out,1,1,1,(1,)in] buffer is read as a row-major [in][out] matrix (docs/model.md §4).
        const size_t at = K == 1 ? size_t(ci) * c.cout + co : (size_t(co) * K + k) * cin + ci;
        full.w(k * cin + ci, co) = raw->data[at];
      }
  if (c.bias) s.bias.assign(c.cout, 0.0f);
  if (bias) s.bias = bias->data;
  if (!c.bn.empty()) {
    // BN(W x + b) = (W x) * scale + (b * scale + shift): the scale goes into W, the rest is the step's bias.
    std::vector<float> scale, shift;
    batch_norm(c.bn, c.cout, 1e-5, scale, shift);
    for (Eigen::Index r = 0; r < full.w.rows(); ++r)
      for (uint32_t co = 0; co < c.cout; ++co) full.w(r, co) *= scale[co];
    if (!s.bias.empty())
      for (uint32_t co = 0; co < c.cout; ++co) shift[co] = float(double(s.bias[co]) * scale[co] + shift[co]);
    s.bias = std::move(shift);
    s.act = c.act;
  }
  return finish_step(std::move(s), c, full);
}

int GraphBuilder::fixed_conv(const Conv& c, const ConvWeights& weights) {
  ConvStep s = start_step(c);
  if (!c.bn.empty() || c.bias) throw Error("model layout: fixed step '" + c.name + "' with a BatchNorm or a bias");
  if (weights.K != uint32_t(s.kernel.volume()) || weights.cin != channels(c.inputs) || weights.cout != c.cout)
    throw Error("model layout: fixed step '" + c.name + "' has weights of another shape");
  s.fixed = true;
  s.act = c.act;
  return finish_step(std::move(s), c, weights);
}

// Splits W's rows by input slot (each input's rows of every kernel offset) and adds the step and its output.
int GraphBuilder::finish_step(ConvStep s, const Conv& c, const ConvWeights& full) {
  const uint32_t K = full.K, cin = full.cin;
  uint32_t row = 0;
  for (int i : c.inputs) {
    const uint32_t ch = g_.slot_channels[size_t(i)];
    ConvWeights part(K, ch, c.cout);
    for (uint32_t k = 0; k < K; ++k) part.w.middleRows(k * ch, ch) = full.w.middleRows(k * cin + row, ch);
    s.weights.push_back(std::move(part));
    row += ch;
  }
  s.output = slot(c.out, c.cout, c.level);
  g_.steps.push_back(std::move(s));
  return g_.steps.back().output;
}

void GraphBuilder::check_all_used() const {
  if (!w_) return;
  for (const auto& [key, t] : *w_)
    if (!used_.count(key))
      throw Error("weights: unexpected tensor '" + key + "' (not part of a " + model_description(g_.config) + ")");
}

}  // namespace flow4d::model
