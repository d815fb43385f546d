#pragma once
// The Flow4D network walked once, over any executor. The walk decides what happens in which order (the
// levels, which kernel map each step reads, the memory plan, the point head on pc0, dropping the residual
// of points outside the range); an executor only knows how to do each thing on its device. A new executor
// (fp16, cooperative matrices, another API) implements NetworkExecutor and leaves the walk alone.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "model/graph.h"
#include "model/slot_plan.h"
#include "model/window_input.h"

namespace flow4d::model {

// The stages of one sample, in the paper's terms (profiles and traces group time by them).
inline constexpr const char* kStageGround = "ground";
inline constexpr const char* kStageWarp = "warp";
inline constexpr const char* kStageVoxelize = "voxelize + VFE";
inline constexpr const char* kStageMaps = "kernel maps";
inline constexpr const char* kStageNetwork = "4D network";
inline constexpr const char* kStageHead = "head";
inline constexpr const char* kStageTransfer = "upload/download";

class NetworkExecutor {
 public:
  // A kernel map an executor built; kIdentityMap for the 1x1x1x1 convs, which read their input rows as is.
  using MapId = int;
  static constexpr MapId kIdentityMap = -1;

  virtual ~NetworkExecutor() = default;

  // Work from here on belongs to `stage` (and, in the 4D network, to the layer `layer`).
  virtual void begin_stage(const char* stage, const std::string& layer = {}) = 0;
  // Starts a sample: warps every frame into pc1's frame and voxelizes the window (level 0's sites).
  virtual void voxelize(const ModelInput& in) = 0;
  // Level `level + 1`: level `level`'s sites pooled by `stride`.
  virtual void add_level(int level, const KernelShape& stride) = 0;
  // Told every level's stride before the first add_level: an executor may build them all at once.
  virtual void plan_levels(const std::vector<KernelShape>& /*strides*/) {}
  virtual uint32_t sites(int level) const = 0;
  // out -> in maps: submanifold at `level`; pooling from `level` to `level + 1`; the inverse of that pooling.
  virtual MapId submanifold_map(int level, const KernelShape& kernel) = 0;
  virtual MapId pooling_map(int level, const KernelShape& stride) = 0;
  virtual MapId inverse_map(int level, const KernelShape& stride) = 0;
  // Every slot's storage for this sample (an executor may also ignore the plan and size slots itself).
  virtual void allocate_slots(const SlotPlan& plan) = 0;
  // Bytes per value of a slot's tensor (4; 2 where the executor stores it as float16), for the plan.
  virtual uint32_t slot_value_bytes(int /*slot*/) const { return 4; }
  // The VFE: per-point features, their mean per level-0 site into `slot`.
  virtual void point_features(int slot) = 0;
  // graph.steps[step] through `map`, reading its input slots and writing its output slot.
  virtual void conv(size_t step, MapId map) = 0;
  // No later step reads `slot` (only called when layers are not kept).
  virtual void release_slot(int slot) = 0;
  // The point head for the `count` points of pc0, which start at `first` among all voxelized points,
  // reading the network's output `slot`; `keep_layers` as finish() will be told (an executor may skip
  // storing the head's intermediate rows otherwise).
  virtual void point_head(uint32_t first, uint32_t count, int slot, bool keep_layers) = 0;
  // Ends the sample: residual and pc0_site (as the executor computed them), the level-0 site count, and
  // with `keep_layers` every named tensor ("point features" of pc0's points, each slot, "head hidden").
  // Nothing when the executor recorded the sample at sizes it guessed and a level did not fit: the walk
  // then records the sample once more, and the executor, which has now seen the real sizes, must finish it.
  virtual std::optional<ModelOutput> finish(bool keep_layers) = 0;
  // Before any of the above: the whole sample by an executor that kept an earlier sample's recorded work
  // and can run it again on this input (what finish() would return), or nothing, and the walk records it.
  virtual std::optional<ModelOutput> replay(const ModelInput& /*in*/, bool /*keep_layers*/) { return std::nullopt; }
};

// The walk's first parts on their own (after executor.voxelize()): every coarser level, then the map each
// step of `graph` reads, in step order.
void add_levels(const ModelGraph& graph, NetworkExecutor& executor);
std::vector<NetworkExecutor::MapId> step_maps(const ModelGraph& graph, NetworkExecutor& executor);

// Runs `graph` on `input` with `executor`. With `keep_layers` every slot keeps its own storage and the
// output holds every layer (for comparing executors), else slots with disjoint lifetimes share memory.
ModelOutput run_network(const ModelGraph& graph, const ModelInput& input, NetworkExecutor& executor,
                        bool keep_layers = false);

}  // namespace flow4d::model
