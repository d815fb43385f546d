#include "model/graph.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <set>

#include "flow4d/error.h"
#include "model/graph_builder.h"

namespace flow4d::model {

namespace {

struct BlockSpec {
  const char* name;
  BlockChannels ch;
  bool pools;  // followed by a strided conv to the next level (the block's output is kept as the skip)
};

// docs/model.md §3, encoder then decoder. Levels: 0 = 512^2 x 32, 4 = 32^2 x 4.
const BlockSpec kEncoder[] = {
    {"STDB_1_1_1", {16, 16, 16}, false}, {"STDB_1_1_2", {16, 16, 32}, true},  {"STDB_2_1_1", {32, 32, 32}, false},
    {"STDB_2_1_2", {32, 32, 64}, true},  {"STDB_3_1_1", {64, 64, 64}, false}, {"STDB_3_1_2", {64, 64, 64}, true},
    {"STDB_4_1_1", {64, 64, 64}, false}, {"STDB_4_1_2", {64, 64, 64}, true},  {"STDB_5_1_1", {64, 64, 64}, false},
    {"STDB_5_1_2", {64, 64, 64}, false},
};
struct DecoderSpec {
  const char* up;
  uint32_t up_in, up_out;
  int level;  // output level of the inverse conv
  BlockSpec block;
};
const DecoderSpec kDecoder[] = {
    {"up_subm_5", 64, 64, 3, {"STDB_4_2_1", {128, 128, 64}, false}},
    {"up_subm_4", 64, 64, 2, {"STDB_3_2_1", {128, 128, 64}, false}},
    {"up_subm_3", 64, 64, 1, {"STDB_2_2_1", {128, 64, 64}, false}},
    {"up_subm_2", 64, 32, 0, {"STDB_1_2_1", {64, 32, 16}, false}},
};

// Flow4D's pooling strides: x, y and z halved three times, then x and y once more (docs/model.md §3).
std::vector<KernelShape> flow4d_strides() {
  const KernelShape xyz{{2, 2, 2, 1}}, xy{{2, 2, 1, 1}};
  return {xyz, xyz, xyz, xy};
}

// The U-Net of blocks: the encoder pools after every block marked so, the decoder upsamples with an inverse
// conv and joins the skip of its level.
int add_unet(GraphBuilder& b, int input) {
  const std::string block = b.config().block;
  const std::vector<KernelShape>& strides = b.graph().level_strides;
  std::vector<int> skips(strides.size() + 1, -1);
  int x = input, level = 0;
  for (const BlockSpec& s : kEncoder) {
    const std::string name = std::string("network_4D.") + s.name;
    x = add_block(b, block, name, s.ch, level, {x});
    if (!s.pools) continue;
    skips[size_t(level)] = x;
    x = b.conv(
        {name + ".pool", ConvStep::Map::Pool, strides[size_t(level)], level + 1, {x}, s.ch.out, "", name + ".pool"});
    ++level;
  }
  for (const DecoderSpec& d : kDecoder) {
    const std::string name = std::string("network_4D.") + d.up;
    const int up = b.conv({name, ConvStep::Map::Inverse, strides[size_t(d.level)], d.level, {x}, d.up_out, "", name});
    x = add_block(b, block, std::string("network_4D.") + d.block.name, d.block.ch, d.level,
                  {up, skips[size_t(d.level)]});
  }
  return x;
}

}  // namespace

void walk_flow4d(GraphBuilder& b) {
  ModelGraph& g = b.graph();
  check_block_type(g.config.block);
  add_vfe(b, "embedder_4D.feature_net");
  g.level_strides = flow4d_strides();
  g.input_slot = b.slot("voxel features", 16, 0);
  g.output_slot = add_unet(b, g.input_slot);
  add_head(b, "pointhead_3D");
}

void add_vfe(GraphBuilder& b, const std::string& prefix) {
  ModelGraph& g = b.graph();
  const std::string key = prefix + ".pfn_layers.0";
  const RawTensor* pfn = b.tensor(key + ".0.weight", {16, 9});
  std::vector<float> scale;
  b.batch_norm(key + ".1", 16, 1e-3, scale, g.vfe_b);
  g.vfe_w = RowMatrix::Zero(9, 16);
  for (int i = 0; pfn && i < 9; ++i)
    for (int o = 0; o < 16; ++o) g.vfe_w(i, o) = pfn->data[size_t(o * 9 + i)] * scale[size_t(o)];
}

void add_head(GraphBuilder& b, const std::string& prefix) {
  ModelGraph& g = b.graph();
  const std::string h = prefix + ".PPmodel_flow.";
  b.linear(h + "0", 32, 32, g.head_w1, g.head_b1);
  std::vector<float> scale, shift;
  b.batch_norm(h + "1", 32, 1e-5, scale, shift);
  for (int o = 0; o < 32; ++o) {
    for (int i = 0; i < 32; ++i) g.head_w1(i, o) *= scale[size_t(o)];
    g.head_b1[size_t(o)] = g.head_b1[size_t(o)] * scale[size_t(o)] + shift[size_t(o)];
  }
  b.linear(h + "3", 3, 32, g.head_w2, g.head_b2);
}

const std::vector<std::string>& model_names() {
  static const std::vector<std::string> names = {kFlow4D, kDeltaFlow};
  return names;
}

std::string model_description(const ModelConfig& c) {
  if (!c.is_deltaflow()) return "Flow4D " + c.block + " model";
  std::string layers;
  for (uint32_t n : c.deltaflow.num_layer) layers += (layers.empty() ? "" : ",") + std::to_string(n);
  char decay[32];
  std::snprintf(decay, sizeof decay, "%g", c.deltaflow.decay_factor);
  return "DeltaFlow model (num_layer [" + layers + "], decay " + decay + ", " + c.deltaflow.decoder + " head)";
}

namespace {

void walk_layout(GraphBuilder& b) {
  const ModelConfig& c = b.config();
  if (c.num_frames() < 2 || c.num_frames() > 10)
    throw Error("num_frames must be 2 to 10, the weights say " + std::to_string(c.num_frames()));
  c.voxels.grid();  // validates range and voxel size
  if (c.model == kFlow4D) return walk_flow4d(b);
  if (c.model == kDeltaFlow) return walk_deltaflow(b);
  throw Error("model '" + c.model + "' is not known (known: flow4d, deltaflow)");
}

}  // namespace

ModelGraph build_graph(const ModelConfig& config, const TensorMap& weights) {
  GraphBuilder b(config, &weights);
  walk_layout(b);
  b.check_all_used();
  return std::move(b.graph());
}

uint64_t ModelGraph::parameter_count() const {
  uint64_t n = uint64_t(vfe_w.size()) + vfe_b.size() + uint64_t(head_w1.size()) + head_b1.size() +
               uint64_t(head_w2.size()) + head_b2.size();
  for (const auto& s : steps) {
    for (const auto& w : s.weights) n += uint64_t(w.w.size());
    n += s.bias.size();
  }
  return n;
}

std::vector<int> ModelGraph::slot_last_use() const {
  std::vector<int> last(slot_names.size(), -1);
  for (size_t i = 0; i < steps.size(); ++i) {
    last[size_t(steps[i].output)] = std::max(last[size_t(steps[i].output)], int(i));
    for (int in : steps[i].reads()) last[size_t(in)] = int(i);
  }
  if (output_slot >= 0) last[size_t(output_slot)] = int(steps.size());
  return last;
}

std::map<std::string, std::vector<int64_t>> model_tensor_shapes(const ModelConfig& config) {
  GraphBuilder b(config, nullptr);
  walk_layout(b);
  return b.shapes();
}

std::map<std::string, std::vector<int64_t>> flow4d_tensor_shapes(const std::string& block) {
  ModelConfig c;
  c.block = block;
  return model_tensor_shapes(c);
}

TensorMap random_flow4d_weights(uint32_t seed, const std::string& block) {
  ModelConfig c;
  c.block = block;
  return random_weights(seed, c);
}

TensorMap random_weights(uint32_t seed, const ModelConfig& config) {
  GraphBuilder b(config, nullptr);
  walk_layout(b);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  TensorMap out;
  for (const auto& [key, shape] : b.shapes()) {
    RawTensor t{shape, {}};
    int64_t n = 1;
    for (int64_t d : shape) n *= d;
    t.data.resize(size_t(n));
    const bool is_bn = b.batch_norms().count(key.substr(0, key.rfind('.'))) > 0;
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
