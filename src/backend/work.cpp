#include "backend/work.h"

namespace flow4d::backend {

void add_network_work(model::Profile& profile, const model::ModelGraph& graph, const model::ModelInput& in,
                      std::span<const cpu::ConvWalk> walks) {
  const cpu::NetworkWork w = cpu::network_work(graph, in, walks);
  profile.real_flops += w.real_flops;
  profile.issued_flops += w.issued_flops;
  for (size_t i = 0; i < graph.steps.size(); ++i) {
    model::Profile::LayerFlops& l = profile.layer_flops[graph.steps[i].name];
    l.real += w.step_real_flops[i];
    if (!w.step_issued_flops.empty()) l.issued += w.step_issued_flops[i];
  }
}

}  // namespace flow4d::backend
