#pragma once
// The Vulkan executor of the Flow4D graph: the same description the CPU executor (host_ref/flow4d_cpu.h)
// runs, on the device. Weights are uploaded once; each run() takes one prepared window of frames.
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "host_ref/flow4d_cpu.h"
#include "model/profile.h"
#include "vk/context.h"

namespace flow4d::model {

class VulkanFlow4D {
 public:
  VulkanFlow4D(vk::Context& ctx, const ref::Flow4DGraph& graph);
  ~VulkanFlow4D();
  ref::ModelOutput run(const ref::ModelInput& input, bool keep_layers = false, Profile* profile = nullptr);

 private:
  struct StepWeights {
    std::vector<std::unique_ptr<vk::Buffer>> w;
    std::unique_ptr<vk::Buffer> bias;
  };
  // A buffer kept across runs under `role`, grown when a sample needs more (design.md principle 6:
  // sized once per sample, reused while sizes fit).
  vk::Buffer& workspace(const std::string& role, uint64_t bytes);

  vk::Context& ctx_;
  const ref::Flow4DGraph& graph_;
  std::map<std::string, std::unique_ptr<vk::Buffer>> workspace_;
  std::vector<StepWeights> steps_;
  std::unique_ptr<vk::Buffer> vfe_w_, vfe_b_, head_w1_, head_b1_, head_w2_, head_b2_;
};

}  // namespace flow4d::model
