#include "model/vulkan_network.h"

#include <cstdlib>
#include <cstring>

#include "flow4d/error.h"
#include "ops/point_head.h"
#include "ops/rows.h"
#include "ops/vfe.h"
#include "ops/sparse_conv.h"
#include "vk/kernel.h"

namespace flow4d::model {

namespace {

std::unique_ptr<vk::Buffer> upload(vk::Context& ctx, const float* data, size_t n) {
  auto b = std::make_unique<vk::Buffer>(ctx, n * 4);
  b->upload(data, n * 4);
  return b;
}
std::unique_ptr<vk::Buffer> upload(vk::Context& ctx, const RowMatrix& m) { return ops::upload_rows(ctx, m); }
std::unique_ptr<vk::Buffer> upload(vk::Context& ctx, const std::vector<float>& v) {
  return upload(ctx, v.data(), v.size());
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// A 0/1 switch of the runtime options: unset keeps `otherwise`.
bool switch_value(const std::string& v, const char* name, bool otherwise) {
  if (v.empty()) return otherwise;
  if (v != "0" && v != "1") throw Error(std::string(name) + "='" + v + "': use 0 or 1");
  return v == "1";
}

}  // namespace

VulkanNetwork::VulkanNetwork(vk::Context& ctx, const ModelGraph& graph, bool half_storage)
    : ctx_(ctx), graph_(graph), half_(half_storage), default_variant_(ops::default_conv_variant(ctx)) {
  // FLOW4D_GUESS_SIZES=0 waits for every sample's site counts, for measuring what the guesses buy.
  sizes_.guess = switch_value(ctx.runtime().guess_sizes, "FLOW4D_GUESS_SIZES", sizes_.guess);
  sizes_.reuse = switch_value(ctx.runtime().reuse_commands, "FLOW4D_REUSE_COMMANDS", sizes_.reuse);
  if (half_ && !ctx.info().storage_buffer_16bit)
    throw Error("precision fp16 (float16 storage) needs storageBuffer16BitAccess, which " + ctx.info().name +
                " does not have; use fp32");
  auto conv_weights = [&](const RowMatrix& m) { return half_ ? ops::upload_rows_half(ctx, m) : upload(ctx, m); };
  for (const auto& s : graph.steps) {
    StepWeights w;
    for (const auto& part : s.weights) w.w.push_back(conv_weights(part.w));
    if (!s.bias.empty()) w.bias = upload(ctx, s.bias);
    if (s.residual >= 0) w.identity = conv_weights(RowMatrix(RowMatrix::Identity(s.cout, s.cout)));
    steps_.push_back(std::move(w));
  }
  vfe_w_ = upload(ctx, graph.vfe_w);
  vfe_b_ = upload(ctx, graph.vfe_b);
  head_w1_ = upload(ctx, graph.head_w1);
  head_b1_ = upload(ctx, graph.head_b1);
  head_w2_ = upload(ctx, graph.head_w2);
  head_b2_ = upload(ctx, graph.head_b2);
  head_packed_ = ops::pack_head_weights(ctx, graph.vfe_w, graph.vfe_b,
                                        {graph.head_w1, graph.head_b1, graph.head_w2, graph.head_b2});
}

VulkanNetwork::~VulkanNetwork() { release_sample(); }

void VulkanNetwork::release_sample() {
  seq_.reset();  // before the buffers it recorded
  maps_.clear();
  levels_.clear();
  level0_.reset();
  vox_ = {};
  guessed_sizes_.clear();
  level_counts_.reset();
  sizes_.drop_kept();
}

vk::Buffer& VulkanNetwork::workspace(const std::string& role, uint64_t bytes) {
  auto& b = workspace_[role];
  if (!b || b->size() < bytes) {
    b.reset();  // free first: the old and the new need not coexist
    b = std::make_unique<vk::Buffer>(ctx_, bytes);
  }
  return *b;
}

void VulkanNetwork::begin_stage(const char* stage, const std::string& layer) {
  stage_ = stage;
  layer_ = layer;
  if (seq_) seq_->set_stage(stage_, layer_);
}

void VulkanNetwork::start_sample() {
  start_ = std::chrono::steady_clock::now();
  ctx_.reset_peak();
  allocations_before_ = ctx_.allocations();
  work_before_ = ctx_.work();
}

namespace {
std::vector<core::FramePoints> frames_of(const ModelInput& in) {
  std::vector<core::FramePoints> frames;
  for (uint32_t t = 0; t < in.points.size(); ++t) frames.push_back({in.points[t], in.to_reference[t], t});
  return frames;
}
}  // namespace

void VulkanNetwork::voxelize(const ModelInput& in) {
  release_sample();         // a kept recording this sample did not fit, or one left over from a failed sample
  ctx_.trim_buffer_pool();  // the previous sample's buffers stay for this one; older unused ones go
  start_sample();
  seq_ = std::make_unique<vk::Sequence>(ctx_);
  seq_->set_stage(stage_, layer_);
  recording_ms_before_ = 0;
  const std::vector<core::FramePoints> frames = frames_of(in);
  // Padded only where the padding keeps the window within what the device can voxelize.
  const std::vector<uint32_t>& padded = sizes_.pad_frames(in, ops::voxelize_point_limit(ctx_));
  // Labels its warp dispatches kWarpDispatch.
  vox_ = ops::record_voxelize(*seq_, frames, graph_.config.voxels, 0, ops::VoxelizePath::automatic, padded);
}

// Level 0 once its site count is known: from the pooling chain's host wait, or a wait of its own.
void VulkanNetwork::start_levels(uint32_t n_sites) {
  vox_.n_sites = n_sites;
  level0_ = std::make_unique<sparse::SiteSet>(vox_.grid, vox_.n_sites, vox_.site_keys);
  levels_ = {level0_.get()};
}

void VulkanNetwork::ensure_level0() {
  if (level0_) return;
  seq_->run();
  uint32_t n_sites = 0;
  vox_.count->download(&n_sites, 4);
  start_levels(n_sites);
}

// Every level at sizes guessed from the last sample (no wait), or learnt from a run of this sample's
// pooling when there is no last one; with guesses off, the exact-size path: the voxelization and every
// level's pooling in one submission, whose one host wait gives every level's site count.
void VulkanNetwork::plan_levels(const std::vector<KernelShape>& strides) {
  if (level0_) return level0_->pool_chain(*seq_, strides);
  if (plan_guessed_levels(strides)) return;
  if (sizes_.guess && learn_sizes(strides)) return;
  std::vector<ops::DeviceDownsample> chain =
      ops::downsample_chain(*seq_, *vox_.site_keys, vox_.n_points, vox_.grid, strides, vox_.count.get());
  if (chain.empty()) return ensure_level0();
  start_levels(chain.front().n_in);
  level0_->add_chain(*seq_, std::move(chain));
}

// The pooling chain at the guessed sizes: no wait, so everything up to the results is one submission.
bool VulkanNetwork::plan_guessed_levels(const std::vector<KernelShape>& strides) {
  const std::vector<uint32_t>* guesses = sizes_.guesses(strides.size() + 1);
  if (!guesses) return false;
  ops::SizedChain chain =
      ops::downsample_chain_sized(*seq_, *vox_.site_keys, vox_.n_points, vox_.grid, strides, *vox_.count, *guesses);
  if (chain.levels.empty()) return false;
  ops::size_voxelization(*seq_, vox_, chain.sizes[0]);
  guessed_sizes_ = chain.sizes;
  level_counts_ = chain.counts;
  start_levels(chain.sizes[0]);
  level0_->add_chain(*seq_, std::move(chain.levels), chain.counts);
  return true;
}

// The first sample: a run of its voxelization and pooling gives the sizes, and the pooling is recorded
// again at them (the voxelization stands) as every later sample's is, so all samples share one
// recording path and one set of buffer sizes.
bool VulkanNetwork::learn_sizes(const std::vector<KernelShape>& strides) {
  const std::vector<uint32_t> counts =
      ops::pooled_site_counts(*seq_, *vox_.site_keys, vox_.n_points, vox_.grid, strides, *vox_.count);
  if (counts.empty()) return false;  // a level takes the hashed path: nothing was recorded
  sizes_.learn(counts);
  if (!plan_guessed_levels(strides))
    throw Error("VulkanNetwork: a pooling chain that took the bitmap path at its counts refused their sizes");
  return true;
}

void VulkanNetwork::add_level(int level, const KernelShape& stride) {
  ensure_level0();
  if (level + 1 != int(levels_.size())) throw Error("VulkanNetwork: levels must be added in order");
  levels_.push_back(&levels_[level]->coarser(*seq_, stride));
}

NetworkExecutor::MapId VulkanNetwork::add_map(const ops::DeviceKernelMap& map) {
  maps_.push_back(&map);
  return MapId(maps_.size() - 1);
}

// SiteSet caches every map, so asking twice records one build.
NetworkExecutor::MapId VulkanNetwork::submanifold_map(int level, const KernelShape& kernel) {
  return add_map(levels_.at(level)->submanifold(*seq_, kernel));
}
NetworkExecutor::MapId VulkanNetwork::pooling_map(int level, const KernelShape& stride) {
  return add_map(levels_.at(level)->downsample(*seq_, stride).map);
}
NetworkExecutor::MapId VulkanNetwork::inverse_map(int level, const KernelShape& stride) {
  return add_map(levels_.at(level)->inverse(*seq_, stride));
}

void VulkanNetwork::allocate_slots(const SlotPlan& plan) {
  slots_.assign(graph_.slot_names.size(), nullptr);
  for (size_t b = 0; b < plan.buffer_bytes.size(); ++b) {
    vk::Buffer& buf = workspace("slots " + std::to_string(b), plan.buffer_bytes[b]);
    for (size_t s = 0; s < slots_.size(); ++s)
      if (plan.buffer_of_slot[s] == int(b)) slots_[s] = &buf;
  }
  size_t unused = plan.buffer_bytes.size();  // free the buffers an earlier plan needed and this one does not
  while (workspace_.erase("slots " + std::to_string(unused)) > 0) ++unused;
  if (half_) {  // sized now, before any conv records it: a buffer may not be replaced while recorded
    uint64_t most = 4;
    for (const ConvStep& st : graph_.steps)
      most = std::max<uint64_t>(most, uint64_t(levels_.at(st.level)->size()) * st.cout * 4);
    partial_ = &workspace("conv partial sums", most);
  }
}

// 9 features -> Linear + BN + ReLU -> mean per voxel, in one pass (no per-point rows for all frames).
void VulkanNetwork::point_features(int slot) {
  ensure_level0();
  ops::voxel_features(*seq_, vox_, graph_.config.voxels, *vfe_w_, *vfe_b_, 16, *slots_[slot]);
}

void VulkanNetwork::conv(size_t step, MapId map) {
  const ConvStep& s = graph_.steps[step];
  const ops::DeviceKernelMap* m = map == kIdentityMap ? nullptr : maps_.at(map);
  std::vector<ops::ConvTerm> terms;
  for (size_t j = 0; j < s.inputs.size(); ++j)
    terms.push_back(
        {slots_[s.inputs[j]], graph_.slot_channels[s.inputs[j]], m, steps_[step].w[j].get(), slot_half(s.inputs[j])});
  // The shortcut joins as one more term, through the identity map with W = I: exact (x * 1 and + 0 round
  // nothing, in float16 too), added before the bias and activation like the CPU's epilogue, with no shader of its own.
  if (s.residual >= 0)
    terms.push_back({slots_[s.residual], s.cout, nullptr, steps_[step].identity.get(), slot_half(s.residual)});
  const uint32_t n_out = levels_.at(s.level)->size();
  const ConvShape shape = conv_shape(graph_, s, n_out);
  const ops::ConvVariant v = forced_ ? *forced_ : tuning_ ? tuning_->variant(shape) : default_variant_;
  step_shapes_.resize(graph_.steps.size());
  step_variants_.resize(graph_.steps.size());
  step_shapes_[step] = shape.key();
  step_variants_[step] = v;
  if (profile_) profile_->conv_variants[s.name] = v.name() + " (" + shape.key() + ")";
  const ops::ConvStorage storage{half_, slot_half(s.output), partial_};
  ops::sparse_conv(*seq_, terms, n_out, s.cout, {steps_[step].bias.get(), s.act, 0.01f}, *slots_[s.output], v, storage,
                   levels_.at(s.level)->live());
}

// Over pc0's padded points, at their place among the padded frames; only the real ones are read back.
void VulkanNetwork::point_head(uint32_t /*first, unpadded*/, uint32_t count, int slot, bool keep_layers) {
  const std::vector<uint32_t>& padded = sizes_.padded();
  if (padded.size() < 2 || count > padded[padded.size() - 2]) throw Error("VulkanNetwork: point_head before voxelize");
  uint32_t first = 0;
  for (size_t t = 0; t + 2 < padded.size(); ++t) first += padded[t];
  const uint32_t n0 = padded[padded.size() - 2];
  pc0_count_ = count;
  pc0_site_ = &workspace("head: pc0 sites", uint64_t(n0) * 4);
  residual_ = &workspace("head: residual", uint64_t(n0) * 3 * 4);
  point_feats_ = keep_layers ? &workspace("head: point features", uint64_t(n0) * 16 * 4) : nullptr;
  hidden_ = keep_layers ? &workspace("head: hidden", uint64_t(n0) * 32 * 4) : nullptr;
  const ops::HeadOutputs out{*residual_, *pc0_site_, point_feats_, hidden_};
  if (ops::fused_head_fits(ctx_, vox_.n_sites))  // one pass, no per-point rows unless they are kept
    return ops::point_head(*seq_, vox_, graph_.config.voxels, *head_packed_, *slots_[slot], first, n0, out);
  ops::point_head_rows(*seq_, vox_, graph_.config.voxels,
                       {*vfe_w_, *vfe_b_, *head_w1_, *head_b1_, *head_w2_, *head_b2_}, *slots_[slot], first, n0, out);
}

bool VulkanNetwork::read_real_sites() {
  std::vector<uint32_t> real;
  if (level_counts_)
    real = level_counts_->download_as<uint32_t>(guessed_sizes_.size());
  else
    for (const sparse::SiteSet* l : levels_) real.push_back(l->size());
  return sizes_.observe(real, guessed_sizes_);
}

// A sample recorded at guessed sizes in one submission is kept for the samples after it to replay.
std::optional<ModelOutput> VulkanNetwork::finish(bool keep_layers) {
  const bool keep = sizes_.reuse && level_counts_ && seq_->submissions() == 0;
  seq_->run(keep);
  if (seq_->kept()) sizes_.keep(guessed_sizes_, keep_layers);
  return collect(keep_layers);
}

// The kept recording on this sample's points and poses: no commands recorded, one host wait.
std::optional<ModelOutput> VulkanNetwork::replay(const ModelInput& in, bool keep_layers) {
  if (!sizes_.fits_kept(in, keep_layers)) return std::nullopt;  // voxelize() drops the kept recording
  start_sample();
  recording_ms_before_ = seq_->recording_ms();
  seq_->clear_timings();
  try {
    ops::rewrite_inputs(vox_, frames_of(in));
    pc0_count_ = in.pc0_model_points();
    seq_->replay();
  } catch (...) {  // a device error or timeout: the kept commands may still be pending, never reuse them
    release_sample();
    throw;
  }
  std::optional<ModelOutput> out = collect(keep_layers);
  if (out) {  // a replay that outgrew a level was recorded after all
    ++replays_;
    if (profile_) ++profile_->replays;
  }
  return out;
}

std::optional<ModelOutput> VulkanNetwork::collect(bool keep_layers) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!read_real_sites()) {  // the next recording uses sizes from these counts, which fit
    ++size_misses_;
    if (profile_) record_profile(false);
    release_sample();
    return std::nullopt;
  }
  ModelOutput out;
  const std::vector<uint32_t>& real_sites = sizes_.real();
  out.sites = real_sites.at(0);
  out.pc0_site = pc0_site_->download_as<int32_t>(pc0_count_);
  out.residual = residual_->download_as<float>(size_t(pc0_count_) * 3);
  if (keep_layers) {
    out.layers["point features"] = ops::download_rows(*point_feats_, pc0_count_, 16);
    for (size_t i = 0; i < slots_.size(); ++i)
      out.layers[graph_.slot_names[i]] =
          slot_half(int(i))
              ? ops::download_rows_half(*slots_[i], real_sites.at(graph_.slot_levels[i]), graph_.slot_channels[i])
              : ops::download_rows(*slots_[i], real_sites.at(graph_.slot_levels[i]), graph_.slot_channels[i]);
    out.layers["head hidden"] = ops::download_rows(*hidden_, pc0_count_, 32);
  }
  if (profile_) {
    profile_->add_host(kStageTransfer, "download results", ms_since(t0));
    record_profile(true);
  }
  if (!sizes_.has_kept()) release_sample();
  return out;
}

// A sample recorded again counts its first recording's time and work too, which were spent.
void VulkanNetwork::record_profile(bool finished) {
  Profile& p = *profile_;
  const size_t first = p.dispatches.size();
  p.add(*seq_, std::chrono::duration<double, std::milli>(start_ - p.origin).count());
  for (size_t i = first; i < p.dispatches.size(); ++i)
    if (p.dispatches[i].name == ops::kWarpDispatch) p.dispatches[i].stage = kStageWarp;
  p.wall_ms += ms_since(start_);
  p.record_ms +=
      seq_->recording_ms() - recording_ms_before_;  // every submission of the sample, not the waits between them
  p.peak_device_bytes = std::max(p.peak_device_bytes, ctx_.memory_peak());
  (p.samples == 0 ? p.first_allocations : p.later_allocations) += ctx_.allocations() - allocations_before_;
  const vk::Context::WorkCounts& now = ctx_.work();
  p.work.dispatches += now.dispatches - work_before_.dispatches;
  p.work.barriers += now.barriers - work_before_.barriers;
  p.work.transfers += now.transfers - work_before_.transfers;
  p.work.host_waits += now.host_waits - work_before_.host_waits;
  p.samples += finished ? 1 : 0;
  p.size_misses += finished ? 0 : 1;
  p.device = ctx_.info().name;
}

}  // namespace flow4d::model
