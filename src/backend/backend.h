#pragma once
// One way to run the network, behind one interface: the executor with its device, its ground
// segmentation, its work counting and its name. The Engine (src/api/engine.cpp) holds one and never asks
// which it is; registry.cpp is the only place that names each backend.
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/runtime_options.h"
#include "flow4d/ground.h"
#include "model/graph.h"
#include "model/profile.h"
#include "model/window_input.h"

namespace flow4d::backend {

struct BackendOptions {
  std::string device;            // device selector (Vulkan)
  bool validation = false;       // the Khronos validation layer (Vulkan)
  bool fp16 = false;             // float16 storage of the 4D network (Vulkan)
  bool tuned = true;             // read this device's conv tuning (Vulkan)
  core::RuntimeOptions runtime;  // the environment's switches, read at the API edge
};

class Backend {
 public:
  virtual ~Backend() = default;
  // The network on one prepared window; `keep_layers` keeps every layer's output (for a check).
  // `profile`, when not null, receives the run's times and its floating-point work.
  virtual model::ModelOutput run(const model::ModelInput& in, bool keep_layers, model::Profile* profile) = 0;
  // A frame's ground mask from its points, on this backend's processor, timed into `profile` if given.
  virtual std::vector<uint8_t> segment_ground(std::span<const float> xyz, const GroundParams& params,
                                              model::Profile* profile) = 0;
  // What it runs on, for people: the device, or the CPU executor and its kernels.
  virtual std::string device_name() const = 0;
  // Where its conv variants came from (empty where there is no choice), for the profile.
  virtual std::string tuning() const { return {}; }
  // False for the pose baseline, which runs no network (no range warnings, nothing to check).
  virtual bool runs_network() const { return true; }
  // True where a check against the CPU executor means something (not for the CPU executor itself).
  virtual bool checked_against_cpu() const { return false; }
  virtual uint64_t validation_errors() const { return 0; }
};

// The backends, by name, in the order they are offered: "vulkan", "cpu", "pose".
std::vector<std::string> backend_names();
// A backend of that name for `graph` (which must outlive it). Throws flow4d::Error naming the choices for
// an unknown name, and whatever the backend throws when it cannot start (no usable device).
std::unique_ptr<Backend> make_backend(const std::string& name, const model::ModelGraph& graph,
                                      const BackendOptions& options);

// The CPU executor's run of the whole network, every layer kept: what a check compares against.
model::ModelOutput reference_run(const model::ModelGraph& graph, const model::ModelInput& in);

}  // namespace flow4d::backend
