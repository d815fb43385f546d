// The CPU backend: the CPU executor (the definitions' results, on the processor's fastest kernels), each
// stage timed on the host, and ground segmentation by its definition.
#include <chrono>

#include "backend/backends.h"
#include "backend/work.h"
#include "cpu/network.h"
#include "cpu/row_gemm.h"
#include "host_ref/ground_segmentation.h"

namespace flow4d::backend {

namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

class CpuBackend final : public Backend {
 public:
  CpuBackend(const model::ModelGraph& graph, cpu::CpuKernels kernels) : graph_(graph), kernels_(kernels) {}

  model::ModelOutput run(const model::ModelInput& in, bool keep_layers, model::Profile* profile) override {
    const auto t0 = std::chrono::steady_clock::now();
    cpu::StageTimer timer;
    if (profile)
      timer = [profile](const std::string& stage, const std::string& layer, double ms) {
        profile->add_host(stage, layer.empty() ? stage : layer, ms);
        profile->host.back().layer = layer;
      };
    cpu::CpuNetwork executor(graph_, timer, kernels_);
    model::ModelOutput out = model::run_network(graph_, in, executor, keep_layers);
    if (profile) {
      profile->wall_ms += ms_since(t0);
      profile->samples += 1;
      profile->device = device_name();
      add_network_work(*profile, graph_, in);
    }
    return out;
  }

  std::vector<uint8_t> segment_ground(std::span<const float> xyz, const GroundParams& params,
                                      model::Profile* profile) override {
    return segment_ground_on_cpu(xyz, params, profile);
  }

  // Which kernels the convs run (cpu/row_gemm.h): they differ in speed and rounding.
  std::string device_name() const override {
    return std::string("CPU executor (") + cpu::cpu_kernels_name(kernels_) + " kernels)";
  }

 private:
  const model::ModelGraph& graph_;
  cpu::CpuKernels kernels_;
};

}  // namespace

std::vector<uint8_t> segment_ground_on_cpu(std::span<const float> xyz, const GroundParams& params,
                                           model::Profile* profile) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<uint8_t> mask = ref::segment_ground(xyz, params);
  if (profile) profile->add_host(model::kStageGround, "ground segmentation", ms_since(t0));
  return mask;
}

std::unique_ptr<Backend> make_cpu_backend(const model::ModelGraph& graph, const BackendOptions& options) {
  return std::make_unique<CpuBackend>(graph, cpu::kernels_from_name(options.runtime.cpu_kernels));
}

model::ModelOutput reference_run(const model::ModelGraph& graph, const model::ModelInput& in) {
  return cpu::run_flow4d_cpu(graph, in, true);
}

}  // namespace flow4d::backend
