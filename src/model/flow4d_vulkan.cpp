#include "model/flow4d_vulkan.h"

#include <chrono>

#include "flow4d/error.h"
#include "ops/rows.h"
#include "ops/sparse_conv.h"
#include "ops/voxelize.h"
#include "model/slot_plan.h"
#include "sparse/site_set.h"
#include "vk/kernel.h"

namespace flow4d::model {

namespace {

std::unique_ptr<vk::Buffer> upload(vk::Context& ctx, const float* data, size_t n) {
  auto b = std::make_unique<vk::Buffer>(ctx, n * 4);
  b->upload(data, n * 4);
  return b;
}
std::unique_ptr<vk::Buffer> upload(vk::Context& ctx, const ref::RowMatrix& m) { return ops::upload_rows(ctx, m); }
std::unique_ptr<vk::Buffer> upload(vk::Context& ctx, const std::vector<float>& v) { return upload(ctx, v.data(), v.size()); }

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

VulkanFlow4D::VulkanFlow4D(vk::Context& ctx, const ref::Flow4DGraph& graph) : ctx_(ctx), graph_(graph) {
  for (const auto& s : graph.steps) {
    StepWeights w;
    for (const auto& part : s.weights) w.w.push_back(upload(ctx, part.w));
    if (!s.bias.empty()) w.bias = upload(ctx, s.bias);
    steps_.push_back(std::move(w));
  }
  vfe_w_ = upload(ctx, graph.vfe_w);
  vfe_b_ = upload(ctx, graph.vfe_b);
  head_w1_ = upload(ctx, graph.head_w1);
  head_b1_ = upload(ctx, graph.head_b1);
  head_w2_ = upload(ctx, graph.head_w2);
  head_b2_ = upload(ctx, graph.head_b2);
}

VulkanFlow4D::~VulkanFlow4D() = default;

vk::Buffer& VulkanFlow4D::workspace(const std::string& role, uint64_t bytes) {
  auto& b = workspace_[role];
  if (!b || b->size() < bytes) {
    b.reset();  // free first: the old and the new need not coexist
    b = std::make_unique<vk::Buffer>(ctx_, bytes);
  }
  return *b;
}

ref::ModelOutput VulkanFlow4D::run(const ref::ModelInput& in, bool keep_layers, Profile* profile) {
  const auto t_start = std::chrono::steady_clock::now();
  const ref::ModelConfig& cfg = graph_.config;
  const uint32_t F = cfg.num_frames();
  if (in.points.size() != F) throw Error("VulkanFlow4D: wrong number of frames");
  ctx_.trim_buffer_pool();  // the previous sample's buffers stay for this one; older unused ones go
  ctx_.reset_peak();
  const uint64_t allocations_before = ctx_.allocations();
  vk::Sequence seq(ctx_);

  // Warp, voxelize (the op labels its own dispatches "warp" and "voxelize"; stage them here).
  std::vector<ref::FramePoints> frames;
  for (uint32_t t = 0; t < F; ++t) frames.push_back({in.points[t], in.to_reference[t], t});
  seq.set_stage(kStageVoxelize);
  ops::DeviceVoxelization v = ops::voxelize(seq, frames, cfg.voxels);
  const uint32_t N = v.n_points, M = v.n_sites;

  // Site sets of every level, and every kernel map, built once (SiteSet caches them).
  seq.set_stage(kStageMaps);
  std::vector<sparse::SiteSet*> levels;
  sparse::SiteSet level0(v.grid, M, v.site_keys);
  levels.push_back(&level0);
  for (int l = 0; l + 1 < ref::Flow4DGraph::kLevels; ++l)
    levels.push_back(&levels[l]->coarser(seq, ref::Flow4DGraph::pool_stride(l)));
  std::vector<const ops::DeviceKernelMap*> maps(graph_.steps.size(), nullptr);
  for (size_t i = 0; i < graph_.steps.size(); ++i) {
    const ref::ConvStep& s = graph_.steps[i];
    switch (s.map) {
      case ref::ConvStep::Map::Submanifold: maps[i] = &levels[s.level]->submanifold(seq, s.kernel); break;
      case ref::ConvStep::Map::Pool: maps[i] = &levels[s.level - 1]->downsample(seq, s.kernel).map; break;
      case ref::ConvStep::Map::Inverse: maps[i] = &levels[s.level]->inverse(seq, s.kernel); break;
      case ref::ConvStep::Map::Identity: break;
    }
  }

  // The memory plan: every level's size is known now, so slots with disjoint lifetimes share buffers.
  std::vector<uint32_t> level_sites;
  for (const sparse::SiteSet* l : levels) level_sites.push_back(l->size());
  const SlotPlan plan = plan_slots(graph_, level_sites, !keep_layers);
  std::vector<vk::Buffer*> slots(graph_.slot_names.size(), nullptr);
  for (size_t b = 0; b < plan.buffer_bytes.size(); ++b) {
    vk::Buffer& buf = workspace("slots " + std::to_string(b), plan.buffer_bytes[b]);
    for (size_t s = 0; s < slots.size(); ++s)
      if (plan.buffer_of_slot[s] == int(b)) slots[s] = &buf;
  }
  size_t unused = plan.buffer_bytes.size();  // free the buffers an earlier plan needed and this one does not
  while (workspace_.erase("slots " + std::to_string(unused)) > 0) ++unused;

  // VFE: 9 features -> Linear + BN + ReLU -> mean per voxel.
  seq.set_stage(kStageVoxelize);
  vk::Buffer& features = workspace("vfe features", uint64_t(N) * 9 * 4);
  vk::Buffer& point_feats = workspace("point features", uint64_t(N) * 16 * 4);
  struct VfePush { float min_voxel[4]; uint32_t grid[4]; uint32_t n; };
  const auto& vs = cfg.voxels;
  seq.dispatch_items(ctx_.kernel("vfe_features"), {*v.warped, *v.point_site, *v.site_keys, *v.site_mean, features},
                     VfePush{{vs.min[0], vs.min[1], vs.min[2], vs.voxel}, {v.grid.x, v.grid.y, v.grid.z, v.grid.t}, N}, N, "vfe");
  ops::linear_rows(seq, features, N, 9, *vfe_w_, 16, {vfe_b_.get(), ref::Activation::ReLU}, point_feats);
  ops::segment_mean(seq, v, point_feats, 16, *slots[graph_.input_slot]);

  // The 4D network, step by step.
  for (size_t i = 0; i < graph_.steps.size(); ++i) {
    const ref::ConvStep& s = graph_.steps[i];
    seq.set_stage(kStageNetwork, s.name);
    const uint32_t n_out = levels[s.level]->size();
    std::vector<ops::ConvTerm> terms;
    for (size_t j = 0; j < s.inputs.size(); ++j)
      terms.push_back({slots[s.inputs[j]], graph_.slot_channels[s.inputs[j]], maps[i], steps_[i].w[j].get()});
    ops::sparse_conv(seq, terms, n_out, s.cout, {steps_[i].bias.get(), s.act, 0.01f}, *slots[s.output]);
  }

  // Point head on pc0's points (time index F - 2).
  seq.set_stage(kStageHead);
  uint32_t base = 0;
  for (uint32_t t = 0; t + 2 < F; ++t) base += uint32_t(in.points[t].size() / 3);
  const uint32_t n0 = uint32_t(in.points[F - 2].size() / 3);
  vk::Buffer& pc0_site = workspace("head: pc0 sites", uint64_t(n0) * 4);
  vk::Buffer& pc0_feats = workspace("head: point features", uint64_t(n0) * 16 * 4);
  vk::Buffer& voxel_of_point = workspace("head: voxel features", uint64_t(n0) * 16 * 4);
  vk::Buffer& head_in = workspace("head: input", uint64_t(n0) * 32 * 4);
  vk::Buffer& hidden = workspace("head: hidden", uint64_t(n0) * 32 * 4);
  vk::Buffer& residual = workspace("head: residual", uint64_t(n0) * 3 * 4);
  seq.copy(*v.point_site, pc0_site, uint64_t(n0) * 4, uint64_t(base) * 4);
  seq.copy(point_feats, pc0_feats, uint64_t(n0) * 64, uint64_t(base) * 64);
  ops::gather_rows(seq, *slots[graph_.output_slot], 16, pc0_site, n0, voxel_of_point);
  ops::concat_rows(seq, voxel_of_point, 16, pc0_feats, 16, n0, head_in);
  ops::linear_rows(seq, head_in, n0, 32, *head_w1_, 32, {head_b1_.get(), ref::Activation::ReLU}, hidden);
  ops::linear_rows(seq, hidden, n0, 32, *head_w2_, 3, {head_b2_.get(), ref::Activation::None}, residual);
  seq.run();

  const auto t0 = std::chrono::steady_clock::now();
  ref::ModelOutput out;
  out.sites = M;
  out.pc0_site = pc0_site.download_as<int32_t>(n0);
  out.residual = residual.download_as<float>(size_t(n0) * 3);
  for (uint32_t j = 0; j < n0; ++j)
    if (out.pc0_site[j] < 0) out.residual[3 * j] = out.residual[3 * j + 1] = out.residual[3 * j + 2] = 0.0f;
  if (keep_layers) {
    out.layers["point features"] = ops::download_rows(point_feats, N, 16);
    for (size_t i = 0; i < slots.size(); ++i)
      out.layers[graph_.slot_names[i]] = ops::download_rows(*slots[i], levels[graph_.slot_levels[i]]->size(), graph_.slot_channels[i]);
    out.layers["head hidden"] = ops::download_rows(hidden, n0, 32);
    ref::RowMatrix r(n0, 3);
    std::copy(out.residual.begin(), out.residual.end(), r.data());
    out.layers["residual flow"] = r;
  }
  if (profile) {
    const size_t first = profile->dispatches.size();
    profile->add(seq, std::chrono::duration<double, std::milli>(t_start - profile->origin).count());
    for (size_t i = first; i < profile->dispatches.size(); ++i)  // ops::voxelize names its warp dispatches "warp"
      if (profile->dispatches[i].name == "warp") profile->dispatches[i].stage = kStageWarp;
    profile->add_host(kStageTransfer, "download results", ms_since(t0));
    profile->wall_ms += ms_since(t_start);
    profile->peak_device_bytes = std::max(profile->peak_device_bytes, ctx_.memory_peak());
    (profile->samples == 0 ? profile->first_allocations : profile->later_allocations) += ctx_.allocations() - allocations_before;
    profile->samples += 1;
    profile->device = ctx_.info().name;
  }
  return out;
}

}  // namespace flow4d::model
