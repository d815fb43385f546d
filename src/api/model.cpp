// flow4d::Model: weights from a converted checkpoint, or the untrained stand-in.
#include "api/model_data.h"
#include "flow4d/error.h"
#include "model/weights.h"

namespace flow4d {

namespace {

uint64_t learnable_parameters(const model::ModelConfig& config) {
  uint64_t n = 0;
  for (const auto& [key, shape] : model::model_tensor_shapes(config)) {
    if (key.find("running_") != std::string::npos) continue;
    uint64_t v = 1;
    for (int64_t d : shape) v *= uint64_t(d);
    n += v;
  }
  return n;
}

std::shared_ptr<Model::Data> describe(model::ModelGraph graph, std::string source, bool untrained) {
  auto d = std::make_shared<Model::Data>();
  const auto& v = graph.config.voxels;
  const core::Grid g = v.grid();
  ModelInfo& i = d->info;
  i.frames = graph.config.num_frames();
  i.range_min = v.min;
  i.range_max = v.max;
  i.voxel_size = v.voxel;
  i.grid = {g.x, g.y, g.z, g.t};
  i.model = graph.config.model;
  i.block = graph.config.is_deltaflow() ? "" : graph.config.block;
  i.description = model::model_description(graph.config);
  i.parameters = learnable_parameters(graph.config);
  i.folded_values = graph.parameter_count();
  i.convs = graph.steps.size();
  i.source = std::move(source);
  i.untrained = untrained;
  d->graph = std::move(graph);
  return d;
}

}  // namespace

Model Model::load(const std::string& path) { return Model(describe(model::load_graph(path), path, false)); }

Model Model::untrained(uint32_t frames, uint32_t seed, const std::string& block) {
  if (frames < 2)
    throw Error("a Flow4D model needs at least 2 frames (pc0 and pc1), asked for " + std::to_string(frames));
  model::ModelConfig cfg;
  cfg.voxels.frames = frames;
  cfg.block = block;
  return Model(describe(model::untrained_graph(cfg, seed), "untrained (seed " + std::to_string(seed) + ")", true));
}

Model Model::untrained_deltaflow(uint32_t frames, uint32_t seed) {
  if (frames < 2)
    throw Error("a DeltaFlow model needs at least 2 frames (pc0 and pc1), asked for " + std::to_string(frames));
  model::ModelConfig cfg;
  cfg.model = model::kDeltaFlow;
  cfg.voxels.frames = frames;
  return Model(describe(model::untrained_graph(cfg, seed), "untrained (seed " + std::to_string(seed) + ")", true));
}

const ModelInfo& Model::info() const { return data_->info; }

}  // namespace flow4d
