#pragma once
// The Vulkan executor of the Flow4D network: each NetworkExecutor operation recorded into one Sequence per
// sample, run at finish(). Weights are uploaded once; workspace buffers are kept across samples and grown
// when a sample needs more (docs/principles.md principle 6).
#include <chrono>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "model/conv_tuning.h"
#include "model/network.h"
#include "model/profile.h"
#include "model/sample_sizes.h"
#include "ops/voxelize.h"
#include "sparse/site_set.h"
#include "vk/context.h"

namespace flow4d::model {

class VulkanNetwork final : public NetworkExecutor {
 public:
  // `half_storage`: conv weights and the 4D network's tensors in float16, sums in float32
  // (ops::ConvStorage; the device needs 16-bit storage). The VFE's output and the head's input stay float32.
  VulkanNetwork(vk::Context& ctx, const ModelGraph& graph, bool half_storage = false);
  ~VulkanNetwork() override;
  // Where the next samples' GPU times, transfers and memory are added (nullptr: nowhere).
  void set_profile(Profile* profile) { profile_ = profile; }
  // The conv variant of each shape class (nullptr: the default everywhere), or one variant for every conv
  // (for measuring it: model/conv_tuning.h).
  void set_tuning(const ConvTuning* tuning) {
    tuning_ = tuning;
    release_sample();  // a kept recording has the old variants in it
  }
  void force_variant(const ops::ConvVariant& v) {
    forced_ = v;
    release_sample();
  }
  // Each sample is recorded at every level's size guessed from the sample before (a little larger,
  // rounded: src/model/vulkan_network.cpp), so it is one submission and one host wait; the first sample
  // learns its sizes from a voxelization and pooling run of its own (two waits), and a sample a level
  // outgrows is recorded again (finish() says so). Off: every sample waits for its site counts before
  // the network is recorded (two waits), and buffers have the counts' exact sizes. On by default.
  void set_guess_sizes(bool on) {
    sizes_.guess = on;
    release_sample();  // a kept recording is at guessed sizes
  }
  // A sample recorded in one submission keeps its command buffer, with every buffer it binds, and the
  // next sample that fits it (each frame at most as many points as the recording was padded to, every
  // level's guessed size the same or a little larger: src/model/vulkan_network.cpp) runs it again with new
  // points and poses instead of being recorded. Frames are padded for it with points that join no site.
  // On by default; FLOW4D_REUSE_COMMANDS=0 turns it off.
  void set_reuse_commands(bool on) {
    sizes_.reuse = on;
    release_sample();
  }
  // Samples that ran a kept command buffer since construction (and needed no recording after it).
  int replays() const { return replays_; }
  // Samples that had to be recorded again since construction.
  int size_misses() const { return size_misses_; }
  // The shape class (ConvShape::key) and the variant of every conv step of the last sample.
  const std::vector<std::string>& step_shapes() const { return step_shapes_; }
  const std::vector<ops::ConvVariant>& step_variants() const { return step_variants_; }
  // The whole network on this executor (run_network with it).
  ModelOutput run(const ModelInput& in, bool keep_layers = false) {
    return run_network(graph_, in, *this, keep_layers);
  }

  void begin_stage(const char* stage, const std::string& layer) override;
  void voxelize(const ModelInput& in) override;
  void plan_levels(const std::vector<KernelShape>& strides) override;
  void add_level(int level, const KernelShape& stride) override;
  uint32_t sites(int level) const override { return levels_.at(level)->size(); }
  MapId submanifold_map(int level, const KernelShape& kernel) override;
  MapId pooling_map(int level, const KernelShape& stride) override;
  MapId inverse_map(int level, const KernelShape& stride) override;
  void allocate_slots(const SlotPlan& plan) override;
  uint32_t slot_value_bytes(int slot) const override { return slot_half(slot) ? 2 : 4; }
  void point_features(int slot) override;
  void conv(size_t step, MapId map) override;
  void release_slot(int) override {}  // the slot plan already shares memory between disjoint lifetimes
  void point_head(uint32_t first, uint32_t count, int slot, bool keep_layers) override;
  std::optional<ModelOutput> finish(bool keep_layers) override;
  std::optional<ModelOutput> replay(const ModelInput& in, bool keep_layers) override;

 private:
  struct StepWeights {
    std::vector<std::unique_ptr<vk::Buffer>> w;
    std::unique_ptr<vk::Buffer> bias;
    std::unique_ptr<vk::Buffer> identity;  // cout x cout, for a step with a residual
  };
  // A buffer kept across runs under `role`, grown when a sample needs more.
  vk::Buffer& workspace(const std::string& role, uint64_t bytes);
  MapId add_map(const ops::DeviceKernelMap& map);
  bool slot_half(int slot) const { return half_ && slot != graph_.input_slot && slot != graph_.output_slot; }
  void record_profile(bool finished);
  void start_sample();
  // After the sample's submission: its outputs, or nothing when a level outgrew its guessed size.
  std::optional<ModelOutput> collect(bool keep_layers);
  bool plan_guessed_levels(const std::vector<KernelShape>& strides);
  bool learn_sizes(const std::vector<KernelShape>& strides);
  // Each level's real site count once the sample has run (into sizes_, which guesses the next sample's
  // from them); false when a level did not fit its guessed size.
  bool read_real_sites();
  // Returns the sample's site sets, maps and voxelization to the buffer pool, where the next sample
  // finds them (the pool frees only what a whole sample did not reuse); a kept recording goes with them.
  void release_sample();
  void start_levels(uint32_t n_sites);
  void ensure_level0();

  vk::Context& ctx_;
  const ModelGraph& graph_;
  bool half_ = false;
  vk::Buffer* partial_ = nullptr;  // half storage: float32 running sums of multi-pass convs (sized per sample)
  Profile* profile_ = nullptr;
  const ConvTuning* tuning_ = nullptr;
  ops::ConvVariant default_variant_;  // the device's, read once (FLOW4D_CONV_VARIANT is checked at construction)
  std::optional<ops::ConvVariant> forced_;
  std::vector<std::string> step_shapes_;
  std::vector<ops::ConvVariant> step_variants_;
  SampleSizes sizes_;  // the sizes each sample is recorded at, and the kept recording's fit (seq_ run with keep)
  int replays_ = 0;
  int size_misses_ = 0;
  std::map<std::string, std::unique_ptr<vk::Buffer>> workspace_;
  std::vector<StepWeights> steps_;
  std::unique_ptr<vk::Buffer> vfe_w_, vfe_b_, head_w1_, head_b1_, head_w2_, head_b2_;
  std::unique_ptr<vk::Buffer> head_packed_;  // the fused head's weights (ops::pack_head_weights)

  // The sample being recorded.
  std::string stage_, layer_;
  std::chrono::steady_clock::time_point start_;
  uint64_t allocations_before_ = 0;
  double recording_ms_before_ = 0;  // the Sequence's recording time before this sample (a replay's is its recording's)
  vk::Context::WorkCounts work_before_;
  std::unique_ptr<vk::Sequence> seq_;
  ops::DeviceVoxelization vox_;
  std::unique_ptr<sparse::SiteSet> level0_;
  std::vector<sparse::SiteSet*> levels_;      // level0_ and the coarser sets it owns
  std::vector<uint32_t> guessed_sizes_;       // each level's size when this sample was recorded at guesses
  std::shared_ptr<vk::Buffer> level_counts_;  // and their real counts, on the device
  std::vector<const ops::DeviceKernelMap*> maps_;
  std::vector<vk::Buffer*> slots_;
  vk::Buffer* point_feats_ = nullptr;
  vk::Buffer *pc0_site_ = nullptr, *hidden_ = nullptr, *residual_ = nullptr;
  uint32_t pc0_count_ = 0;  // pc0's real points (the head runs over its padded ones)
};

}  // namespace flow4d::model
