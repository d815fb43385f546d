#include "model/graph.h"

#include <algorithm>
#include <cmath>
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

// Point stage: Linear(9, 16, no bias) -> BN(eps 1e-3) -> ReLU.
void add_vfe(GraphBuilder& b) {
  Flow4DGraph& g = b.graph();
  const std::string key = "embedder_4D.feature_net.pfn_layers.0";
  const RawTensor* pfn = b.tensor(key + ".0.weight", {16, 9});
  std::vector<float> scale;
  b.batch_norm(key + ".1", 16, 1e-3, scale, g.vfe_b);
  g.vfe_w = RowMatrix::Zero(9, 16);
  for (int i = 0; pfn && i < 9; ++i)
    for (int o = 0; o < 16; ++o) g.vfe_w(i, o) = pfn->data[size_t(o * 9 + i)] * scale[size_t(o)];
}

// The U-Net of blocks: the encoder pools after every block marked so, the decoder upsamples with an inverse
// conv and joins the skip of its level.
int add_unet(GraphBuilder& b, int input) {
  const std::string block = b.config().block;
  std::vector<int> skips(Flow4DGraph::kLevels, -1);
  int x = input, level = 0;
  for (const BlockSpec& s : kEncoder) {
    const std::string name = std::string("network_4D.") + s.name;
    x = add_block(b, block, name, s.ch, level, {x});
    if (!s.pools) continue;
    skips[size_t(level)] = x;
    x = b.conv({name + ".pool",
                ConvStep::Map::Pool,
                Flow4DGraph::pool_stride(level),
                level + 1,
                {x},
                s.ch.out,
                "",
                name + ".pool"});
    ++level;
  }
  for (const DecoderSpec& d : kDecoder) {
    const std::string name = std::string("network_4D.") + d.up;
    const int up =
        b.conv({name, ConvStep::Map::Inverse, Flow4DGraph::pool_stride(d.level), d.level, {x}, d.up_out, "", name});
    x = add_block(b, block, std::string("network_4D.") + d.block.name, d.block.ch, d.level,
                  {up, skips[size_t(d.level)]});
  }
  return x;
}

// Point head: Linear(32, 32) -> BN -> ReLU -> Linear(32, 3).
void add_head(GraphBuilder& b) {
  Flow4DGraph& g = b.graph();
  const std::string h = "pointhead_3D.PPmodel_flow.";
  b.linear(h + "0", 32, 32, g.head_w1, g.head_b1);
  std::vector<float> scale, shift;
  b.batch_norm(h + "1", 32, 1e-5, scale, shift);
  for (int o = 0; o < 32; ++o) {
    for (int i = 0; i < 32; ++i) g.head_w1(i, o) *= scale[size_t(o)];
    g.head_b1[size_t(o)] = g.head_b1[size_t(o)] * scale[size_t(o)] + shift[size_t(o)];
  }
  b.linear(h + "3", 3, 32, g.head_w2, g.head_b2);
}

void walk_layout(GraphBuilder& b) {
  const ModelConfig& c = b.config();
  check_block_type(c.block);
  if (c.num_frames() < 2 || c.num_frames() > 10)
    throw Error("num_frames must be 2 to 10, the weights say " + std::to_string(c.num_frames()));
  c.voxels.grid();  // validates range and voxel size
  add_vfe(b);
  Flow4DGraph& g = b.graph();
  g.input_slot = b.slot("voxel features", 16, 0);
  g.output_slot = add_unet(b, g.input_slot);
  add_head(b);
}

}  // namespace

Flow4DGraph build_flow4d_graph(const ModelConfig& config, const TensorMap& weights) {
  GraphBuilder b(config, &weights);
  walk_layout(b);
  b.check_all_used();
  return std::move(b.graph());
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
    last[size_t(steps[i].output)] = std::max(last[size_t(steps[i].output)], int(i));
    for (int in : steps[i].reads()) last[size_t(in)] = int(i);
  }
  if (output_slot >= 0) last[size_t(output_slot)] = int(steps.size());
  return last;
}

std::map<std::string, std::vector<int64_t>> flow4d_tensor_shapes(const std::string& block) {
  ModelConfig c;
  c.block = block;
  GraphBuilder b(c, nullptr);
  walk_layout(b);
  return b.shapes();
}

TensorMap random_flow4d_weights(uint32_t seed, const std::string& block) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  TensorMap out;
  for (const auto& [key, shape] : flow4d_tensor_shapes(block)) {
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
