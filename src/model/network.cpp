#include "model/network.h"

#include "flow4d/error.h"

namespace flow4d::model {

void add_levels(const ModelGraph& graph, NetworkExecutor& ex) {
  ex.plan_levels(graph.level_strides);
  for (int l = 0; l + 1 < graph.levels(); ++l) ex.add_level(l, graph.level_strides[size_t(l)]);
}

// Each map is built once by the executor, which may hand the same one to several steps.
std::vector<NetworkExecutor::MapId> step_maps(const ModelGraph& graph, NetworkExecutor& ex) {
  std::vector<NetworkExecutor::MapId> maps;
  for (const ConvStep& s : graph.steps) {
    switch (s.map) {
      case ConvStep::Map::Submanifold:
        maps.push_back(ex.submanifold_map(s.level, s.kernel));
        break;
      case ConvStep::Map::Pool:
        maps.push_back(ex.pooling_map(s.level - 1, s.kernel));
        break;
      case ConvStep::Map::Inverse:
        maps.push_back(ex.inverse_map(s.level, s.kernel));
        break;
      case ConvStep::Map::Identity:
        maps.push_back(NetworkExecutor::kIdentityMap);
        break;
    }
  }
  return maps;
}

namespace {

// Everything up to finish().
void record_sample(const ModelGraph& graph, const ModelInput& in, NetworkExecutor& ex, bool keep_layers) {
  ex.begin_stage(kStageVoxelize);
  ex.voxelize(in);

  // Every level and every map before the network, so they are built (and timed) as one stage.
  ex.begin_stage(kStageMaps);
  add_levels(graph, ex);
  const std::vector<NetworkExecutor::MapId> maps = step_maps(graph, ex);

  // Every level's size is known now, so slots with disjoint lifetimes can share memory.
  std::vector<uint32_t> level_sites;
  for (int l = 0; l < graph.levels(); ++l) level_sites.push_back(ex.sites(l));
  std::vector<uint32_t> value_bytes;
  for (size_t s = 0; s < graph.slot_names.size(); ++s) value_bytes.push_back(ex.slot_value_bytes(int(s)));
  ex.allocate_slots(plan_slots(graph, level_sites, !keep_layers, value_bytes));

  ex.begin_stage(kStageVoxelize);
  ex.point_features(graph.input_slot);

  const std::vector<int> last_use = graph.slot_last_use();
  for (size_t i = 0; i < graph.steps.size(); ++i) {
    const ConvStep& s = graph.steps[i];
    ex.begin_stage(kStageNetwork, s.name);
    ex.conv(i, maps[i]);
    if (!keep_layers)
      for (int slot : s.reads())
        if (last_use[slot] == int(i)) ex.release_slot(slot);
  }

  // The head predicts for pc0 (time index F - 2) only.
  ex.begin_stage(kStageHead);
  ex.point_head(in.pc0_offset(), in.pc0_model_points(), graph.output_slot, keep_layers);
}

}  // namespace

ModelOutput run_network(const ModelGraph& graph, const ModelInput& in, NetworkExecutor& ex, bool keep_layers) {
  if (in.points.size() != graph.config.num_frames())
    throw Error("the model needs " + std::to_string(graph.config.num_frames()) + " frames, the input has " +
                std::to_string(in.points.size()));
  std::optional<ModelOutput> done = ex.replay(in, keep_layers);
  if (!done) {
    record_sample(graph, in, ex, keep_layers);
    done = ex.finish(keep_layers);
  }
  if (!done) {  // recorded at guessed sizes that were too small: once more, at sizes the executor now knows
    record_sample(graph, in, ex, keep_layers);
    done = ex.finish(keep_layers);
    if (!done) throw Error("the executor did not finish a sample recorded a second time");
  }
  ModelOutput out = std::move(*done);

  // A point outside the range has no site and so no residual: its flow is the ego motion alone.
  const size_t n0 = out.pc0_site.size();
  if (out.residual.size() != 3 * n0)
    throw Error("executor returned " + std::to_string(out.residual.size()) + " residual values for " +
                std::to_string(n0) + " points");
  for (size_t j = 0; j < n0; ++j)
    if (out.pc0_site[j] < 0) out.residual[3 * j] = out.residual[3 * j + 1] = out.residual[3 * j + 2] = 0.0f;
  if (keep_layers) {
    RowMatrix r(Eigen::Index(n0), 3);
    std::copy(out.residual.begin(), out.residual.end(), r.data());
    out.layers["residual flow"] = std::move(r);
  }
  return out;
}

}  // namespace flow4d::model
