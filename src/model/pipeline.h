#pragma once
// Running Flow4D over a log: choosing each target frame's window (history clamped at the start), one
// interface over both executors, and comparing them layer by layer (--check).
#include <memory>
#include <string>
#include <vector>

#include "host_ref/flow4d_cpu.h"
#include "model/flow4d_vulkan.h"
#include "model/profile.h"

namespace flow4d::model {

// Frames feeding the prediction for `target` (pc0): target - (F - 2) .. target + 1, indices below 0
// clamped to 0 (flow4d-model.md §1). Needs target + 1 < total.
std::vector<size_t> window_indices(size_t target, uint32_t num_frames, size_t total);

enum class Backend { Vulkan, Cpu };

class Executor {
 public:
  // `ctx` is needed for (and only used by) the Vulkan backend.
  Executor(const ref::Flow4DGraph& graph, Backend backend, vk::Context* ctx);
  ref::ModelOutput run(const ref::ModelInput& in, bool keep_layers = false, Profile* profile = nullptr);
  Backend backend() const { return backend_; }

 private:
  const ref::Flow4DGraph& graph_;
  Backend backend_;
  std::unique_ptr<VulkanFlow4D> vulkan_;
};

struct LayerDiff {
  std::string name;
  size_t values = 0;
  double max_abs = 0, max_rel = 0;  // rel: max |a - b| / max(1e-6, max |b|) over the layer
};
// Vulkan (a) against CPU (b), every layer both have, in the graph's order.
std::vector<LayerDiff> compare_layers(const ref::Flow4DGraph& graph, const ref::ModelOutput& a, const ref::ModelOutput& b);
double max_abs_diff(const std::vector<float>& a, const std::vector<float>& b);

}  // namespace flow4d::model
