#include "model/graph.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <set>

#include "flow4d/error.h"

namespace flow4d::model {

namespace {

struct BlockSpec {
  const char* name;
  uint32_t in, mid, out;
  int pool_level;  // -1, or the level whose sites this block's pool reads (its own level)
};

// docs/model.md §3, encoder then decoder. Levels: 0 = 512^2 x 32, 4 = 32^2 x 4.
const BlockSpec kEncoder[] = {
    {"STDB_1_1_1", 16, 16, 16, -1}, {"STDB_1_1_2", 16, 16, 32, 0}, {"STDB_2_1_1", 32, 32, 32, -1},
    {"STDB_2_1_2", 32, 32, 64, 1},  {"STDB_3_1_1", 64, 64, 64, -1}, {"STDB_3_1_2", 64, 64, 64, 2},
    {"STDB_4_1_1", 64, 64, 64, -1}, {"STDB_4_1_2", 64, 64, 64, 3},  {"STDB_5_1_1", 64, 64, 64, -1},
    {"STDB_5_1_2", 64, 64, 64, -1},
};
struct DecoderSpec {
  const char* up;
  uint32_t up_in, up_out;
  int level;  // output level of the inverse conv
  BlockSpec block;
};
const DecoderSpec kDecoder[] = {
    {"up_subm_5", 64, 64, 3, {"STDB_4_2_1", 128, 128, 64, -1}},
    {"up_subm_4", 64, 64, 2, {"STDB_3_2_1", 128, 128, 64, -1}},
    {"up_subm_3", 64, 64, 1, {"STDB_2_2_1", 128, 64, 64, -1}},
    {"up_subm_2", 64, 32, 0, {"STDB_1_2_1", 64, 32, 16, -1}},
};
const KernelShape kSpatial{{3, 3, 3, 1}}, kTemporal{{1, 1, 1, 3}};

std::vector<int64_t> conv_shape(uint32_t out, const KernelShape& k, uint32_t in) {
  return {out, k.k[0], k.k[1], k.k[2], k.k[3], in};
}

void add_bn(std::map<std::string, std::vector<int64_t>>& s, const std::string& prefix, int64_t n) {
  for (const char* p : {"weight", "bias", "running_mean", "running_var"}) s[prefix + "." + p] = {n};
}

std::string shape_str(const std::vector<int64_t>& s) {
  std::string out = "[";
  for (size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + "]";
}

class Builder {
 public:
  Builder(const ModelConfig& c, const TensorMap& w) : w_(w) { g_.config = c; }

  const RawTensor& get(const std::string& key) {
    auto it = w_.find(key);
    if (it == w_.end()) throw Error("weights: missing tensor '" + key + "'");
    used_.insert(key);
    return it->second;
  }

  int slot(const std::string& name, uint32_t channels, int level) {
    g_.slot_names.push_back(name);
    g_.slot_channels.push_back(channels);
    g_.slot_levels.push_back(level);
    return int(g_.slot_names.size() - 1);
  }

  // BatchNorm in eval mode as y = x * scale + shift.
  void bn(const std::string& prefix, size_t n, double eps, std::vector<float>& scale, std::vector<float>& shift) {
    const auto& gamma = get(prefix + ".weight").data;
    const auto& beta = get(prefix + ".bias").data;
    const auto& mean = get(prefix + ".running_mean").data;
    const auto& var = get(prefix + ".running_var").data;
    scale.resize(n);
    shift.resize(n);
    for (size_t c = 0; c < n; ++c) {
      const double s = double(gamma[c]) / std::sqrt(double(var[c]) + eps);
      scale[c] = float(s);
      shift[c] = float(double(beta[c]) - double(mean[c]) * s);
    }
  }

  // A conv whose checkpoint weight is [out, k..., in]; folded into one ConvWeights per input block.
  int conv(const std::string& name, ConvStep::Map map, const KernelShape& kernel, int level, std::vector<int> inputs,
           uint32_t cout, const std::string& bn_prefix, const std::string& out_name) {
    ConvStep s;
    s.name = name;
    s.bn = bn_prefix;
    s.map = map;
    s.kernel = map == ConvStep::Map::Identity ? KernelShape{} : kernel;
    s.level = level;
    s.inputs = inputs;
    s.cout = cout;
    uint32_t cin = 0;
    for (int i : inputs) cin += g_.slot_channels[i];
    const RawTensor& raw = get(name + ".weight");
    const KernelShape wk = map == ConvStep::Map::Identity ? KernelShape{} : kernel;
    if (raw.shape != conv_shape(cout, wk, cin))
      throw Error("weights: '" + name + ".weight' has shape " + shape_str(raw.shape) + ", expected " +
                  shape_str(conv_shape(cout, wk, cin)));
    const uint32_t K = uint32_t(wk.volume());
    ConvWeights full(K, cin, cout);
    for (uint32_t k = 0; k < K; ++k)
      for (uint32_t ci = 0; ci < cin; ++ci)
        for (uint32_t co = 0; co < cout; ++co) {
          // spconv computes a kernel of volume 1 as features @ weight.view(in, out): the stored
          // [out,1,1,1,1,in] buffer is read as a row-major [in][out] matrix (docs/model.md §4).
          const size_t at = K == 1 ? size_t(ci) * cout + co : (size_t(co) * K + k) * cin + ci;
          full.w(k * cin + ci, co) = raw.data[at];
        }
    if (!bn_prefix.empty()) {
      std::vector<float> scale;
      bn(bn_prefix, cout, 1e-5, scale, s.bias);
      for (Eigen::Index r = 0; r < full.w.rows(); ++r)
        for (uint32_t co = 0; co < cout; ++co) full.w(r, co) *= scale[co];
      s.act = Activation::LeakyReLU;
    }
    uint32_t row = 0;
    for (int i : inputs) {
      const uint32_t c = g_.slot_channels[i];
      ConvWeights part(K, c, cout);
      for (uint32_t k = 0; k < K; ++k) part.w.middleRows(k * c, c) = full.w.middleRows(k * cin + row, c);
      s.weights.push_back(std::move(part));
      row += c;
    }
    s.output = slot(out_name, cout, level);
    g_.steps.push_back(std::move(s));
    return g_.steps.back().output;
  }

  // STDB-P: S1, T1 on x; F1 on [S1, T1, x]; S2, T2 on F1; y on [S2, T2, F1].
  int block(const BlockSpec& b, int level, const std::vector<int>& x) {
    const std::string p = std::string("network_4D.") + b.name + ".";
    using M = ConvStep::Map;
    const int s1 = conv(p + "spatial_conv_1", M::Submanifold, kSpatial, level, x, b.mid, p + "bn_s_1", p + "S1");
    const int t1 = conv(p + "temporal_conv_1", M::Submanifold, kTemporal, level, x, b.mid, p + "bn_t_1", p + "T1");
    std::vector<int> f1_in = {s1, t1};
    f1_in.insert(f1_in.end(), x.begin(), x.end());
    const int f1 = conv(p + "fusion_conv_1", M::Identity, {}, level, f1_in, b.mid, p + "bn_fusion_1", p + "F1");
    const int s2 = conv(p + "spatial_conv_2", M::Submanifold, kSpatial, level, {f1}, b.mid, p + "bn_s_2", p + "S2");
    const int t2 = conv(p + "temporal_conv_2", M::Submanifold, kTemporal, level, {f1}, b.mid, p + "bn_t_2", p + "T2");
    return conv(p + "fusion_conv_2", M::Identity, {}, level, {s2, t2, f1}, b.out, p + "bn_fusion_2",
                std::string("network_4D.") + b.name);
  }

  Flow4DGraph build() {
    const ModelConfig& c = g_.config;
    if (c.block != "STDB-P") throw Error("model block type '" + c.block + "' is not supported (only STDB-P)");
    if (c.num_frames() < 2 || c.num_frames() > 10)
      throw Error("num_frames must be 2 to 10, the weights say " + std::to_string(c.num_frames()));
    c.voxels.grid();  // validates range and voxel size

    // Point stage: Linear(9, 16, no bias) -> BN(eps 1e-3) -> ReLU.
    const RawTensor& pfn = get("embedder_4D.feature_net.pfn_layers.0.0.weight");
    if (pfn.shape != std::vector<int64_t>{16, 9})
      throw Error("weights: 'embedder_4D.feature_net.pfn_layers.0.0.weight' has shape " + shape_str(pfn.shape) + ", expected [16, 9]");
    std::vector<float> scale;
    bn("embedder_4D.feature_net.pfn_layers.0.1", 16, 1e-3, scale, g_.vfe_b);
    g_.vfe_w.resize(9, 16);
    for (int i = 0; i < 9; ++i)
      for (int o = 0; o < 16; ++o) g_.vfe_w(i, o) = pfn.data[o * 9 + i] * scale[o];

    g_.input_slot = slot("voxel features", 16, 0);
    std::vector<int> skips(Flow4DGraph::kLevels, -1);
    int x = g_.input_slot, level = 0;
    for (const BlockSpec& b : kEncoder) {
      x = block(b, level, {x});
      if (b.pool_level >= 0) {
        skips[level] = x;
        const std::string p = std::string("network_4D.") + b.name + ".pool";
        x = conv(p, ConvStep::Map::Pool, Flow4DGraph::pool_stride(level), level + 1, {x}, b.out, "", p);
        ++level;
      }
    }
    for (const DecoderSpec& d : kDecoder) {
      const std::string name = std::string("network_4D.") + d.up;
      const int up = conv(name, ConvStep::Map::Inverse, Flow4DGraph::pool_stride(d.level), d.level, {x}, d.up_out, "", name);
      x = block(d.block, d.level, {up, skips[d.level]});
    }
    g_.output_slot = x;

    // Point head: Linear(32, 32) -> BN -> ReLU -> Linear(32, 3).
    const std::string h = "pointhead_3D.PPmodel_flow.";
    auto linear = [&](const std::string& key, int64_t out, int64_t in, RowMatrix& w, std::vector<float>& b) {
      const RawTensor& wt = get(key + ".weight");
      const RawTensor& bt = get(key + ".bias");
      if (wt.shape != std::vector<int64_t>{out, in}) throw Error("weights: '" + key + ".weight' has shape " + shape_str(wt.shape));
      if (bt.shape != std::vector<int64_t>{out}) throw Error("weights: '" + key + ".bias' has shape " + shape_str(bt.shape));
      w.resize(in, out);
      for (int64_t i = 0; i < in; ++i)
        for (int64_t o = 0; o < out; ++o) w(i, o) = wt.data[o * in + i];
      b = bt.data;
    };
    linear(h + "0", 32, 32, g_.head_w1, g_.head_b1);
    std::vector<float> shift;
    bn(h + "1", 32, 1e-5, scale, shift);
    for (int o = 0; o < 32; ++o) {
      for (int i = 0; i < 32; ++i) g_.head_w1(i, o) *= scale[o];
      g_.head_b1[o] = g_.head_b1[o] * scale[o] + shift[o];
    }
    linear(h + "3", 3, 32, g_.head_w2, g_.head_b2);

    for (const auto& [key, t] : w_)
      if (!used_.count(key)) throw Error("weights: unexpected tensor '" + key + "' (not part of a Flow4D " + c.block + " model)");
    // Every tensor was also checked against the official shape list.
    const auto shapes = flow4d_tensor_shapes();
    for (const auto& [key, t] : w_) {
      if (shapes.at(key) != t.shape)
        throw Error("weights: '" + key + "' has shape " + shape_str(t.shape) + ", expected " + shape_str(shapes.at(key)));
      int64_t n = 1;
      for (int64_t d : t.shape) n *= d;
      if (size_t(n) != t.data.size()) throw Error("weights: '" + key + "' holds " + std::to_string(t.data.size()) + " values for shape " + shape_str(t.shape));
    }
    return std::move(g_);
  }

 private:
  const TensorMap& w_;
  std::set<std::string> used_;
  Flow4DGraph g_;
};

}  // namespace

Flow4DGraph build_flow4d_graph(const ModelConfig& config, const TensorMap& weights) {
  return Builder(config, weights).build();
}

KernelShape Flow4DGraph::pool_stride(int level) {
  return level < 3 ? KernelShape{{2, 2, 2, 1}} : KernelShape{{2, 2, 1, 1}};
}

uint64_t Flow4DGraph::parameter_count() const {
  uint64_t n = uint64_t(vfe_w.size()) + vfe_b.size() + uint64_t(head_w1.size()) + head_b1.size() +
               uint64_t(head_w2.size()) + head_b2.size();
  for (const auto& s : steps) {
    for (const auto& w : s.weights) n += uint64_t(w.w.size());
    n += s.bias.size();
  }
  return n;
}

std::vector<int> Flow4DGraph::slot_last_use() const {
  std::vector<int> last(slot_names.size(), -1);
  for (size_t i = 0; i < steps.size(); ++i) {
    last[steps[i].output] = std::max(last[steps[i].output], int(i));
    for (int in : steps[i].inputs) last[in] = int(i);
  }
  if (output_slot >= 0) last[output_slot] = int(steps.size());
  return last;
}

std::map<std::string, std::vector<int64_t>> flow4d_tensor_shapes() {
  std::map<std::string, std::vector<int64_t>> s;
  auto block = [&](const BlockSpec& b) {
    const std::string p = std::string("network_4D.") + b.name + ".";
    const int64_t i = b.in, m = b.mid, o = b.out;
    s[p + "spatial_conv_1.weight"] = conv_shape(m, kSpatial, i);
    s[p + "temporal_conv_1.weight"] = conv_shape(m, kTemporal, i);
    s[p + "fusion_conv_1.weight"] = {m, 1, 1, 1, 1, 2 * m + i};
    s[p + "spatial_conv_2.weight"] = conv_shape(m, kSpatial, m);
    s[p + "temporal_conv_2.weight"] = conv_shape(m, kTemporal, m);
    s[p + "fusion_conv_2.weight"] = {o, 1, 1, 1, 1, 3 * m};
    for (const char* bn : {"bn_s_1", "bn_t_1", "bn_fusion_1", "bn_s_2", "bn_t_2"}) add_bn(s, p + bn, m);
    add_bn(s, p + "bn_fusion_2", o);
    if (b.pool_level >= 0) s[p + "pool.weight"] = conv_shape(o, Flow4DGraph::pool_stride(b.pool_level), o);
  };
  for (const BlockSpec& b : kEncoder) block(b);
  for (const DecoderSpec& d : kDecoder) {
    s[std::string("network_4D.") + d.up + ".weight"] = conv_shape(d.up_out, Flow4DGraph::pool_stride(d.level), d.up_in);
    block(d.block);
  }
  s["embedder_4D.feature_net.pfn_layers.0.0.weight"] = {16, 9};
  add_bn(s, "embedder_4D.feature_net.pfn_layers.0.1", 16);
  s["pointhead_3D.PPmodel_flow.0.weight"] = {32, 32};
  s["pointhead_3D.PPmodel_flow.0.bias"] = {32};
  add_bn(s, "pointhead_3D.PPmodel_flow.1", 32);
  s["pointhead_3D.PPmodel_flow.3.weight"] = {3, 32};
  s["pointhead_3D.PPmodel_flow.3.bias"] = {3};
  return s;
}

TensorMap random_flow4d_weights(uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  TensorMap out;
  for (const auto& [key, shape] : flow4d_tensor_shapes()) {
    RawTensor t{shape, {}};
    int64_t n = 1;
    for (int64_t d : shape) n *= d;
    t.data.resize(size_t(n));
    const bool is_bn = key.find("bn_") != std::string::npos || key.find("pfn_layers.0.1") != std::string::npos ||
                       key.find("PPmodel_flow.1") != std::string::npos;
    const std::string leaf = key.substr(key.rfind('.') + 1);
    if (is_bn && leaf == "running_var") {
      for (auto& v : t.data) v = 0.5f + 0.5f * (u(rng) + 1.0f);
    } else if (is_bn && leaf == "weight") {
      for (auto& v : t.data) v = 0.8f + 0.2f * u(rng);
    } else if (is_bn) {  // bias, running_mean
      for (auto& v : t.data) v = 0.1f * u(rng);
    } else if (leaf == "bias") {
      for (auto& v : t.data) v = 0.05f * u(rng);
    } else {
      const int64_t fan_in = n / shape[0];
      const float scale = std::sqrt(3.0f / float(fan_in));  // unit variance for unit-variance inputs
      for (auto& v : t.data) v = scale * u(rng);
    }
    out.emplace(key, std::move(t));
  }
  return out;
}

}  // namespace flow4d::model
