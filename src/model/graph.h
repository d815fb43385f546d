#pragma once
// A model as one description that every executor runs (docs/principles.md principle 1): the point stage
// (VFE), the network as an ordered list of sparse convs over tensor slots on site levels, and the point head,
// with BatchNorm folded into the weights and the 1x1 layout quirk applied once, here (docs/model.md §3-6, §8).
// Flow4D's network is 4D; DeltaFlow's is 3D (the engine's 4D with one time step) after a delta that folds the
// frames' sites into one level, and the same head reads it back on the frames' sites.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/conv_types.h"
#include "core/sparse.h"
#include "core/tensor.h"
#include "core/voxel_spec.h"

namespace flow4d::model {

// The op vocabulary the graph is written in: the CPU definitions' own types.
using core::Activation;
using core::ConvWeights;
using core::Grid;
using core::KernelShape;
using core::RawTensor;
using core::RowMatrix;
using core::TensorMap;
using core::VoxelSpec;

// The models the engine runs (docs/model.md): Flow4D's 4D U-Net of blocks, and DeltaFlow's 3D MinkUNet on the
// frames' features folded into one delta (§8).
inline constexpr const char* kFlow4D = "flow4d";
inline constexpr const char* kDeltaFlow = "deltaflow";
const std::vector<std::string>& model_names();
struct ModelConfig;
// "Flow4D STDB-P model", "DeltaFlow model (num_layer [2,2,...], decay 0.4, default head)": for messages and
// ModelInfo::description.
std::string model_description(const ModelConfig& config);

// DeltaFlow's options as OpenSceneFlow's config names them (conf/model/deltaflow.yaml's defaults).
struct DeltaFlowOptions {
  std::vector<uint32_t> planes = {16, 32, 64, 128, 256, 256, 128, 64, 32, 16};  // widths, 10 entries
  std::vector<uint32_t> num_layer = {2, 2, 2, 2, 2, 2, 2, 2, 2};                // blocks per stage (MinkUNet18)
  double decay_factor = 0.4;                                                    // weight of frame k: decay^k
  std::string decoder = "default";                                              // the point head
};

struct ModelConfig {
  ModelConfig() { voxels.frames = 5; }  // the released model: 5 frames, OpenSceneFlow's range
  VoxelSpec voxels;                     // range, voxel size, frames (num_frames)
  std::string model = kFlow4D;          // one of model_names()
  std::string block = "STDB-P";         // Flow4D: one of block_types(); the released weights are STDB-P
  DeltaFlowOptions deltaflow;           // DeltaFlow only
  uint32_t num_frames() const { return voxels.frames; }
  bool is_deltaflow() const { return model == kDeltaFlow; }
};

// The block types a model may be built of (docs/model.md §3): "STDB-P" (the released weights), "STDB-B"
// (sequential), "STDB-D" (dual path) and "Conv4D" (the residual block of full 4D convs).
const std::vector<std::string>& block_types();

// Every learned tensor of a model (prefix `model.` stripped, num_batches_tracked left out: it is a counter,
// not a weight), with its shape: the official checkpoint's for the released configurations.
std::map<std::string, std::vector<int64_t>> model_tensor_shapes(const ModelConfig& config);
// Flow4D of this block type.
std::map<std::string, std::vector<int64_t>> flow4d_tensor_shapes(const std::string& block = "STDB-P");

// Deterministic pseudo-random weights of those shapes: convs scaled by 1/sqrt(fan-in), BatchNorm
// statistics near (0, 1), so activations stay O(1) through each conv. For tests and the demo.
TensorMap random_weights(uint32_t seed, const ModelConfig& config);
TensorMap random_flow4d_weights(uint32_t seed, const std::string& block = "STDB-P");

struct ConvStep {
  enum class Map { Submanifold, Pool, Inverse, Identity };
  std::string name;  // checkpoint module, e.g. "network_4D.STDB_1_1_1.spatial_conv_1" (or the step's name)
  std::string bn;    // its BatchNorm module (e.g. "...bn_s_1"), empty when it has none
  Map map = Map::Identity;
  KernelShape kernel;       // submanifold kernel, or the pooling stride (Pool, Inverse)
  int level = 0;            // output site level (0 = finest); Pool reads level-1, Inverse level+1
  std::vector<int> inputs;  // tensor slots, in concatenation order
  int output = -1;
  uint32_t cout = 0;
  std::vector<ConvWeights> weights;  // one per input: that input's rows of W, BN folded in
  std::vector<float> bias;           // folded BN shift; empty when the conv has no BN
  int residual = -1;                 // a slot added to the output before the activation (Conv4D's shortcut)
  Activation act = Activation::None;
  // Weights the model defines rather than learns (DeltaFlow's delta and its broadcast back to the frames'
  // sites): in no checkpoint, never trained.
  bool fixed = false;
  // Every slot the step reads: its inputs, then its residual.
  std::vector<int> reads() const {
    std::vector<int> r = inputs;
    if (residual >= 0) r.push_back(residual);
    return r;
  }
};

struct ModelGraph {
  ModelConfig config;
  RowMatrix vfe_w;              // 9 x 16, BN folded
  std::vector<float> vfe_b;     // 16
  std::vector<ConvStep> steps;  // execution order
  std::vector<std::string> slot_names;
  std::vector<uint32_t> slot_channels;
  std::vector<int> slot_levels;
  int input_slot = 0, output_slot = -1;
  RowMatrix head_w1, head_w2;  // 32 x 32 (BN folded), 32 x 3
  std::vector<float> head_b1, head_b2;
  // Pooling stride from level l to l + 1; the model has level_strides.size() + 1 site levels.
  std::vector<KernelShape> level_strides;
  int levels() const { return int(level_strides.size()) + 1; }
  uint64_t parameter_count() const;
  // For every slot, the last step that reads it (steps.size() for the output slot, which the head reads;
  // its own step for a slot nobody reads): after that step its memory may be reused.
  std::vector<int> slot_last_use() const;
};

// Builds the graph of config; every key of model_tensor_shapes(config) must be present with its shape (the
// error names the key), and no other key may be present.
ModelGraph build_graph(const ModelConfig& config, const TensorMap& weights);
// The same (the name the Flow4D-only callers know).
inline ModelGraph build_flow4d_graph(const ModelConfig& config, const TensorMap& weights) {
  return build_graph(config, weights);
}

}  // namespace flow4d::model
