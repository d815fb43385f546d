#pragma once
// From a window of frames to what the network reads, and from what it returns to scene flow: the parts of
// Flow4D outside the network (docs/model.md §1, §5), shared by every executor.
#include <array>
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "model/graph.h"

namespace flow4d::model {

using core::Transform;

// One frame as the model sees it, borrowed from the caller.
struct LogFrame {
  std::span<const float> xyz;       // 3 per point
  std::span<const uint8_t> ground;  // 1 per point, non-zero = ground (empty: no ground mask)
  std::array<float, 16> pose;       // city_SE3_egovehicle, row-major 4x4
};

// Frames feeding the prediction for `target` (pc0): target - (F - 2) .. target + 1, indices below 0
// clamped to 0 (docs/model.md §1). Needs target + 1 < total.
std::vector<size_t> window_indices(size_t target, uint32_t num_frames, size_t total);

// inv(to) * from in float64 from the float32 poses, rounded to float32 once.
Transform relative_transform(const std::array<float, 16>& from, const std::array<float, 16>& to);

// The model's view of a window of num_frames frames (oldest first, pc0 second to last, pc1 last).
struct ModelInput {
  std::vector<std::vector<float>> points;  // non-ground points per frame
  std::vector<Transform> to_reference;     // per frame, into pc1's ego frame
  std::vector<uint32_t> pc0_kept;          // pc0 point indices that were fed to the model (non-ground)
  Transform pc0_to_pc1;
  uint32_t pc0_points = 0;  // all of pc0's points, ground included
  // Where pc0's points start in the concatenation of all frames' points, and how many there are.
  uint32_t pc0_offset() const;
  uint32_t pc0_model_points() const { return uint32_t(points[points.size() - 2].size() / 3); }
};
ModelInput prepare_input(std::span<const LogFrame> window, const ModelConfig& config);

// What an executor returns.
struct ModelOutput {
  std::vector<float> residual;              // 3 per pc0 model point (ModelInput::pc0_kept order); 0 if dropped
  std::vector<int32_t> pc0_site;            // per pc0 model point: its level-1 site, or -1 (out of range)
  uint32_t sites = 0;                       // level-1 sites
  std::map<std::string, RowMatrix> layers;  // every named tensor, when asked for (--check)
};

// Flow for every pc0 point: pose flow T p - p, plus the residual where the point went through the model.
struct SceneFlow {
  std::vector<float> flow;          // 3 per pc0 point
  std::vector<uint8_t> is_dynamic;  // |residual| >= 0.05 m
};
SceneFlow compose_flow(std::span<const float> pc0_xyz, const ModelInput& in, const ModelOutput& out);

}  // namespace flow4d::model
