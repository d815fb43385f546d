#pragma once
// Running Flow4D: an Engine holds a model on one device and predicts scene flow for windows of frames.
//
// Thread safety: calls on one Engine from several threads are serialised (every call that reaches the
// device or the profile takes the Engine's lock), so they are safe but take turns; for parallelism give each
// thread its own Engine (Engines on the same Model share its weights on the host). Models are immutable
// and may be shared freely.
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "flow4d/frame.h"
#include "flow4d/ground.h"
#include "flow4d/model.h"
#include "flow4d/export.h"

namespace flow4d {

enum class Backend {
  Vulkan,    // the GLSL compute shaders on a Vulkan device
  Cpu,       // the CPU reference executor (Eigen): the definition the GPU is checked against
  PoseFlow,  // no network: every point gets the ego-motion flow, the baseline any model must beat
};
// "vulkan", "cpu", "pose"; from_string throws flow4d::Error on anything else.
FLOW4D_API const char* to_string(Backend backend);
FLOW4D_API Backend backend_from_string(const std::string& name);
// The backends this build offers, by name, in the order they are offered (for a command's --backend).
FLOW4D_API std::vector<std::string> backend_names();

// How the Vulkan backend stores the 4D network's weights and tensors. Sums are float32 either way; FP16
// halves the bytes every conv reads (the device needs 16-bit storage: `flow4d devices` says), and moves
// the flow by about a millimetre (docs/api.md gives the measured bound). The CPU backend is FP32 only.
enum class Precision { FP32, FP16 };
// "fp32", "fp16"; from_string throws flow4d::Error on anything else.
FLOW4D_API const char* to_string(Precision precision);
FLOW4D_API Precision precision_from_string(const std::string& name);

// Which points are ground (ground points get the ego-motion flow and do not enter the network).
enum class GroundMode {
  Given,  // the frames' own masks (FrameView::ground). A window without any has no ground points; a window
          // where only some frames have one is refused, and predict_log() refuses any frame without one
          // (a log frame without ground_mask: use Auto or None for inputs that have no masks)
  Auto,   // computed from each frame's points (flow4d/ground.h), on the engine's device; given masks are ignored
  None,   // no ground: every point enters the network
};

struct FLOW4D_API EngineOptions {
  Backend backend = Backend::Vulkan;
  std::string device;             // Vulkan device index or name substring; empty: FLOW4D_DEVICE, else the best
  bool check = false;             // also run the CPU reference and compare, layer by layer (Vulkan only)
  double check_tolerance = 1e-4;  // largest final flow difference, m, a check passes with
  bool profile = false;           // time every stage (and, on Vulkan, every dispatch)
  bool validation = false;        // Khronos validation layer (also FLOW4D_VALIDATION=1)
  size_t max_points = 2000000;    // frames with more points are refused
  GroundMode ground = GroundMode::Given;
  GroundParams ground_params;  // for GroundMode::Auto
  bool tuned = true;           // run each conv in the variant `flow4d tune` measured fastest on this device
                               // (read from its tuning file, FLOW4D_TUNING or ~/.cache/flow4d); else defaults
  Precision precision = Precision::FP32;
};

struct FLOW4D_API StageTime {
  std::string
      stage;  // "ground", "warp" (with the voxel keys, on a device), "voxelize + VFE", "kernel maps", "4D network", "head", "upload/download"
  double ms = 0;
};

struct FLOW4D_API LayerDiff {
  std::string layer;
  size_t values = 0;
  double max_abs = 0, max_rel = 0;  // rel: max |diff| / max |reference| over the layer
};

struct FLOW4D_API CheckReport {
  std::vector<LayerDiff> layers;  // every layer, in the network's order
  double flow_max_abs = 0;        // largest final flow difference, m
  bool passed = false;            // flow_max_abs <= EngineOptions::check_tolerance
};

// Scene flow for the target frame pc0 (the window's second to last frame) towards pc1 (the last).
struct FLOW4D_API Prediction {
  std::string timestamp;              // pc0's
  std::vector<float> flow;            // N x 3, m, one row per pc0 point in its order (ground points included)
  std::vector<uint8_t> is_dynamic;    // N: the network's residual is at least 0.05 m
  uint32_t sites = 0;                 // occupied 4D voxels of the window (0: nothing inside the range)
  std::vector<StageTime> stages;      // when EngineOptions::profile
  std::optional<CheckReport> check;   // when EngineOptions::check
  std::vector<std::string> warnings;  // things the caller should know (non-finite points, empty range)
  std::vector<uint8_t> ground;        // N: the ground mask pc0 was predicted with, when GroundMode::Auto
  size_t size() const { return is_dynamic.size(); }
};

class FLOW4D_API Engine {
 public:
  // Opens the device (for the Vulkan backend) and uploads the weights. Throws flow4d::Error when no
  // usable device matches or the options contradict each other.
  explicit Engine(const Model& model, const EngineOptions& options = {});
  ~Engine();
  Engine(Engine&&) noexcept;
  Engine& operator=(Engine&&) noexcept;

  // `window` holds info().frames frames, oldest first. Points outside the model's range and ground points
  // get the ego-motion flow only. Throws flow4d::Error on a wrong frame count, a points array that is not
  // N x 3, a ground mask of another length, a mask on only some frames (GroundMode::Given), a non-finite
  // pose or more than max_points points.
  Prediction predict(std::span<const FrameView> window);

  const ModelInfo& model_info() const;
  const EngineOptions& options() const;
  std::string device_name() const;  // the Vulkan device, "CPU reference (Eigen)" or "pose flow"

  // Over every prediction so far (EngineOptions::profile): the per-stage table, the slowest layers and
  // memory, as text (the `top_layers` slowest; a conv's with its real GFLOP, their rate and the issued / real
  // ratio); or as a Chrome trace file (chrome://tracing, ui.perfetto.dev).
  std::string profile_table(size_t top_layers = 12) const;
  void write_trace(const std::string& path, bool force = false) const;  // an existing file only with force
  // Time the caller spent reading or writing frames, listed under "upload/download" in the profile.
  void add_io_time(const std::string& what, double ms);
  // Validation-layer errors so far (0 without EngineOptions::validation).
  uint64_t validation_errors() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace flow4d
