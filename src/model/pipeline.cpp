#include "model/pipeline.h"

#include <chrono>
#include <cmath>

#include "flow4d/error.h"

namespace flow4d::model {

std::vector<size_t> window_indices(size_t target, uint32_t num_frames, size_t total) {
  if (target + 1 >= total) throw Error("frame " + std::to_string(target) + " has no next frame to predict flow towards");
  std::vector<size_t> w;
  for (int64_t i = int64_t(target) - int64_t(num_frames) + 2; i <= int64_t(target) + 1; ++i) w.push_back(size_t(std::max<int64_t>(0, i)));
  return w;
}

Executor::Executor(const ref::Flow4DGraph& graph, Backend backend, vk::Context* ctx) : graph_(graph), backend_(backend) {
  if (backend == Backend::Vulkan) {
    if (!ctx) throw Error("the Vulkan backend needs a device");
    vulkan_ = std::make_unique<VulkanFlow4D>(*ctx, graph);
  }
}

ref::ModelOutput Executor::run(const ref::ModelInput& in, bool keep_layers, Profile* profile) {
  if (vulkan_) return vulkan_->run(in, keep_layers, profile);
  const auto t0 = std::chrono::steady_clock::now();
  ref::StageTimer timer;
  if (profile)
    timer = [profile](const std::string& stage, const std::string& layer, double ms) {
      profile->add_host(stage, layer.empty() ? stage : layer, ms);
      if (!layer.empty()) profile->host.back().layer = layer;
    };
  ref::ModelOutput out = ref::run_flow4d_cpu(graph_, in, keep_layers, timer);
  if (profile) {
    profile->wall_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    profile->samples += 1;
    profile->device = "CPU reference (Eigen)";
  }
  return out;
}

std::vector<LayerDiff> compare_layers(const ref::Flow4DGraph& graph, const ref::ModelOutput& a, const ref::ModelOutput& b) {
  std::vector<std::string> order = {"point features"};
  order.insert(order.end(), graph.slot_names.begin(), graph.slot_names.end());
  order.push_back("head hidden");
  order.push_back("residual flow");
  std::vector<LayerDiff> out;
  for (const auto& name : order) {
    auto ia = a.layers.find(name), ib = b.layers.find(name);
    if (ia == a.layers.end() || ib == b.layers.end()) continue;
    LayerDiff d{name, size_t(ib->second.size())};
    if (ia->second.rows() != ib->second.rows() || ia->second.cols() != ib->second.cols()) {
      d.max_abs = d.max_rel = INFINITY;
    } else if (d.values) {
      d.max_abs = double((ia->second - ib->second).cwiseAbs().maxCoeff());
      d.max_rel = d.max_abs / std::max(1e-6, double(ib->second.cwiseAbs().maxCoeff()));
    }
    out.push_back(d);
  }
  return out;
}

double max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size()) return INFINITY;
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const double d = std::abs(double(a[i]) - double(b[i]));
    if (std::isnan(d)) {
      if (std::isnan(a[i]) != std::isnan(b[i])) return INFINITY;
      continue;
    }
    m = std::max(m, d);
  }
  return m;
}

}  // namespace flow4d::model
