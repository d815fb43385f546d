#pragma once
// Input preparation shared by both executors (flow4d-model.md §1, §5) and the CPU executor of the Flow4D
// graph: the reference the Vulkan executor is checked against, layer by layer.
#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "host_ref/flow4d_graph.h"

namespace flow4d::ref {

// One frame of a log, as the OpenSceneFlow .h5 layout stores it.
struct LogFrame {
  std::span<const float> xyz;        // 3 per point
  std::span<const uint8_t> ground;   // 1 per point, non-zero = ground (empty: no ground mask)
  std::array<float, 16> pose;        // city_SE3_egovehicle, row-major 4x4
};

// inv(to) * from in float64 from the float32 poses, rounded to float32 once.
Transform relative_transform(const std::array<float, 16>& from, const std::array<float, 16>& to);

// The model's view of a window of num_frames frames (oldest first, pc0 second to last, pc1 last).
struct ModelInput {
  std::vector<std::vector<float>> points;  // non-ground points per frame
  std::vector<Transform> to_reference;     // per frame, into pc1's ego frame
  std::vector<uint32_t> pc0_kept;          // pc0 point indices that were fed to the model (non-ground)
  Transform pc0_to_pc1;
  uint32_t pc0_points = 0;                 // all of pc0's points, ground included
};
ModelInput prepare_input(std::span<const LogFrame> window, const ModelConfig& config);

// What an executor returns.
struct ModelOutput {
  std::vector<float> residual;             // 3 per pc0 model point (ModelInput::pc0_kept order); 0 if dropped
  std::vector<int32_t> pc0_site;           // per pc0 model point: its level-1 site, or -1 (out of range)
  uint32_t sites = 0;                      // level-1 sites
  std::map<std::string, RowMatrix> layers; // every named tensor, when asked for (--check)
};

// Flow for every pc0 point: pose flow T p - p, plus the residual where the point went through the model.
struct SceneFlow {
  std::vector<float> flow;                 // 3 per pc0 point
  std::vector<uint8_t> is_dynamic;         // |residual| >= 0.05 m
};
SceneFlow compose_flow(std::span<const float> pc0_xyz, const ModelInput& in, const ModelOutput& out);

// The 9 VFE features of each point (flow4d-model.md §2) from a voxelization; zeros for dropped points.
RowMatrix vfe_features(const Voxelization& v, const VoxelSpec& spec);

// Told how long each part of a run took on the host: stage is "voxelize + VFE", "kernel maps",
// "4D network" (with the layer's name) or "head".
using StageTimer = std::function<void(const std::string& stage, const std::string& layer, double ms)>;

ModelOutput run_flow4d_cpu(const Flow4DGraph& graph, const ModelInput& input, bool keep_layers = false,
                           const StageTimer& timer = {});

// Floating-point operations of the 4D network on this input, over real (input, output) pairs.
uint64_t network_flops(const Flow4DGraph& graph, const ModelInput& input);

}  // namespace flow4d::ref
