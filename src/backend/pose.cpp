// The pose baseline: no network, every point gets the ego-motion flow (a zero residual), the bar any
// model must clear. Ground segmentation, when asked for, runs its CPU definition.
#include "backend/backends.h"

namespace flow4d::backend {

namespace {

class PoseBackend final : public Backend {
 public:
  model::ModelOutput run(const model::ModelInput& in, bool, model::Profile*) override {
    model::ModelOutput out;
    out.pc0_site.assign(in.pc0_kept.size(), -1);
    out.residual.assign(3 * in.pc0_kept.size(), 0.0f);
    return out;
  }

  std::vector<uint8_t> segment_ground(std::span<const float> xyz, const GroundParams& params,
                                      model::Profile* profile) override {
    return segment_ground_on_cpu(xyz, params, profile);
  }

  std::string device_name() const override { return "pose flow (no network)"; }
  bool runs_network() const override { return false; }
};

}  // namespace

std::unique_ptr<Backend> make_pose_backend(const model::ModelGraph&, const BackendOptions&) {
  return std::make_unique<PoseBackend>();
}

}  // namespace flow4d::backend
