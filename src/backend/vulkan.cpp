// The Vulkan backend: the VulkanNetwork executor on one device, with the device's conv tuning, ground
// segmentation by compute shaders, and the issued work of each conv's walk.
#include "backend/backends.h"
#include "backend/work.h"
#include "model/conv_tuning.h"
#include "model/vulkan_network.h"
#include "ops/conv_order.h"
#include "ops/ground_segmentation.h"
#include "ops/sparse_conv.h"
#include "vk/context.h"

namespace flow4d::backend {

namespace {

class VulkanBackend final : public Backend {
 public:
  VulkanBackend(const model::ModelGraph& graph, const BackendOptions& o)
      : graph_(graph),
        ctx_(std::make_unique<vk::Context>(
            vk::ContextOptions{.device = o.device, .validation = o.validation, .runtime = o.runtime})),
        network_(std::make_unique<model::VulkanNetwork>(*ctx_, graph, o.fp16)),
        tuning_(o.tuned ? model::load_default_tuning(*ctx_) : model::ConvTuning(ops::default_conv_variant(*ctx_))) {
    network_->set_tuning(&tuning_);
    const std::string path = model::default_tuning_path(*ctx_), fallback = tuning_.fallback().name();
    if (tuning_.size())
      tuning_text_ = "tuned: " + std::to_string(tuning_.non_default()) + " of " + std::to_string(tuning_.size()) +
                     " measured shape classes run a variant other than this device's default " + fallback + " (" +
                     path + ")";
    else if (o.tuned)
      tuning_text_ = "this device's default " + fallback + " (no tuning at " + path + "; `flow4d tune` measures them)";
    else
      tuning_text_ = "this device's default " + fallback + " (tuning not read)";
  }

  model::ModelOutput run(const model::ModelInput& in, bool keep_layers, model::Profile* profile) override {
    network_->set_profile(profile);
    model::ModelOutput out = model::run_network(graph_, in, *network_, keep_layers);
    if (profile) add_network_work(*profile, graph_, in, walks());
    return out;
  }

  std::vector<uint8_t> segment_ground(std::span<const float> xyz, const GroundParams& params,
                                      model::Profile* profile) override {
    ops::GroundTimes t;
    std::vector<uint8_t> mask = ops::segment_ground(*ctx_, xyz, params, &t);
    if (profile) profile->add_host(model::kStageGround, "ground segmentation", t.gpu_ms + t.fit_ms);
    return mask;
  }

  std::string device_name() const override { return ctx_->info().name; }
  std::string tuning() const override { return tuning_text_; }
  bool checked_against_cpu() const override { return true; }
  uint64_t validation_errors() const override { return ctx_->validation_enabled() ? ctx_->validation_errors() : 0; }

 private:
  // How each conv walked its rows: its variant's tile and whether it ran in the offset-mask order.
  std::vector<cpu::ConvWalk> walks() const {
    std::vector<cpu::ConvWalk> w;
    for (size_t i = 0; i < network_->step_variants().size(); ++i) {
      const ops::ConvVariant& v = network_->step_variants()[i];
      w.push_back({ops::conv_skip_rows(v, graph_.steps[i].cout, ctx_->info().subgroup_size),
                   v.ordered && ops::conv_row_orders_enabled(*ctx_)});
    }
    return w;
  }

  const model::ModelGraph& graph_;
  std::unique_ptr<vk::Context> ctx_;
  std::unique_ptr<model::VulkanNetwork> network_;
  model::ConvTuning tuning_;
  std::string tuning_text_;
};

}  // namespace

std::unique_ptr<Backend> make_vulkan_backend(const model::ModelGraph& graph, const BackendOptions& options) {
  return std::make_unique<VulkanBackend>(graph, options);
}

}  // namespace flow4d::backend
