#pragma once
// Flow4D weights and what they say about the model: frames, range, grid, size.
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include "flow4d/export.h"

namespace flow4d {

struct FLOW4D_API ModelInfo {
  uint32_t frames = 0;                            // frames per window: pc0 is the second to last, pc1 the last
  std::array<float, 3> range_min{}, range_max{};  // point cloud range, m, in the frame the points are given in
  float voxel_size = 0;                           // cubic voxel edge, m
  std::array<uint32_t, 4> grid{};                 // voxels along x, y, z, and t (= frames)
  std::string model;           // "flow4d" or "deltaflow" (OpenSceneFlow's DeltaFlow, docs/model.md §8)
  std::string description;     // one line: "Flow4D STDB-P model", "DeltaFlow model (num_layer [2,...], decay 0.4, ...)"
  std::string block;           // Flow4D: "STDB-P" (the released model), "STDB-B", "STDB-D" or "Conv4D"; DeltaFlow: ""
  uint64_t parameters = 0;     // learnable parameters of the checkpoint (BatchNorm statistics excluded)
  uint64_t folded_values = 0;  // values the engine runs after folding BatchNorm into the convs
  size_t convs = 0;            // sparse convs in the 4D network
  std::string source;          // the file the weights came from, or "untrained (seed N)"
  bool untrained = false;
};

// Immutable once loaded; copies share the same weights, and one Model may serve many Engines on many threads.
class FLOW4D_API Model {
 public:
  // A .safetensors file written by tools/convert_checkpoint.py. Throws flow4d::Error naming the file and
  // what is wrong: missing, truncated or corrupt, not float32, a missing, extra or misshapen tensor, or
  // metadata that does not describe a Flow4D or DeltaFlow model.
  static Model load(const std::string& path);
  // Deterministic pseudo-random weights of the official shapes (OpenSceneFlow's range), or of another
  // block type of the paper's ablation (docs/model.md §3): for tests, demos and FLOP counts, not for
  // meaningful flow.
  static Model untrained(uint32_t frames = 5, uint32_t seed = 1, const std::string& block = "STDB-P");
  // The same for DeltaFlow in OpenSceneFlow's default configuration (MinkUNet18, decay 0.4, the default
  // head) over Flow4D's default range.
  static Model untrained_deltaflow(uint32_t frames = 5, uint32_t seed = 1);

  const ModelInfo& info() const;

  struct Data;  // implementation
  const Data& data() const { return *data_; }

 private:
  explicit Model(std::shared_ptr<const Data> data) : data_(std::move(data)) {}
  std::shared_ptr<const Data> data_;
};

}  // namespace flow4d
