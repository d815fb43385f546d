#pragma once
// The CPU executor of the Flow4D network: each NetworkExecutor operation done with the CPU definition of
// its op. It is the reference the Vulkan executor is checked against, layer by layer; the walk itself is
// model/network.h's, shared by both.
#include <chrono>
#include <deque>
#include <functional>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "cpu/map_pairs.h"
#include "cpu/row_gemm.h"
#include "host_ref/kernel_map.h"
#include "host_ref/voxelize.h"
#include "model/network.h"

namespace flow4d::cpu {

// The executor computes the definitions' results, in their vocabulary.
using namespace ref;

// Told how long each part of a run took on the host: `stage` is one of model::kStage*, `layer` the conv's
// name in the 4D network (else empty).
using StageTimer = std::function<void(const std::string& stage, const std::string& layer, double ms)>;

class CpuNetwork final : public model::NetworkExecutor {
 public:
  // The convs run on `kernels` (cpu/row_gemm.h).
  explicit CpuNetwork(const model::ModelGraph& graph, StageTimer timer = {}, CpuKernels kernels = cpu_kernels());

  void begin_stage(const char* stage, const std::string& layer) override;
  void voxelize(const model::ModelInput& in) override;
  void add_level(int level, const KernelShape& stride) override;
  uint32_t sites(int level) const override { return uint32_t(levels_.at(level).size()); }
  MapId submanifold_map(int level, const KernelShape& kernel) override;
  MapId pooling_map(int level, const KernelShape& stride) override;
  MapId inverse_map(int level, const KernelShape& stride) override;
  void allocate_slots(const model::SlotPlan&) override;
  void point_features(int slot) override;
  void conv(size_t step, MapId map) override;
  void release_slot(int slot) override { slots_[slot] = RowMatrix(); }
  void point_head(uint32_t first, uint32_t count, int slot, bool keep_layers) override;
  std::optional<model::ModelOutput> finish(bool keep_layers) override;

  // A map built so far, for counting the network's work.
  const KernelMap& map(MapId id) const { return *maps_.at(id); }

 private:
  void lap();

  const model::ModelGraph& graph_;
  StageTimer timer_;
  CpuKernels kernels_;
  std::string stage_, layer_;
  std::chrono::steady_clock::time_point stage_start_;

  Voxelization voxels_;
  RowMatrix point_feats_;
  std::vector<SiteSet> levels_;
  std::deque<Downsample> pools_;          // level l -> l + 1 (a deque: maps_ points into it)
  std::deque<KernelMap> owned_;           // submanifold and inverse maps
  std::vector<const KernelMap*> maps_;    // MapId -> map
  std::vector<Eigen::Index> map_inputs_;  // MapId -> the input rows its entries were checked against
  std::vector<MapPairs> map_pairs_;       // MapId -> its pairs for the AVX2 convs (empty with Eigen's kernels)
  MapId add_map(const KernelMap& map, Eigen::Index input_rows);
  std::map<std::pair<int, std::array<int32_t, 4>>, MapId> submanifold_ids_;
  std::map<int, MapId> inverse_ids_;
  std::vector<RowMatrix> slots_;
  model::ModelOutput out_;
  RowMatrix hidden_;
};

// The whole network on the CPU (the walk with a CpuNetwork).
model::ModelOutput run_flow4d_cpu(const model::ModelGraph& graph, const model::ModelInput& input,
                                  bool keep_layers = false, const StageTimer& timer = {});

}  // namespace flow4d::cpu
