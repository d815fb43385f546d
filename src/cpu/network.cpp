#include "cpu/network.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <tuple>

#include "flow4d/error.h"
#include "host_ref/conv_tiles.h"
#include "cpu/conv.h"
#include "cpu/kernel_map.h"
#include "host_ref/point_features.h"
#include "cpu/point_head.h"
#include "cpu/heap_reuse.h"
#include "cpu/vfe.h"
#include "cpu/voxelize.h"

namespace flow4d::cpu {

CpuNetwork::CpuNetwork(const model::ModelGraph& graph, StageTimer timer, CpuKernels kernels)
    : graph_(graph), timer_(std::move(timer)), kernels_(kernels), stage_start_(std::chrono::steady_clock::now()) {
  keep_freed_memory_for_reuse();
}

void CpuNetwork::lap() {
  const auto now = std::chrono::steady_clock::now();
  if (timer_ && !stage_.empty())
    timer_(stage_, layer_, std::chrono::duration<double, std::milli>(now - stage_start_).count());
  stage_start_ = now;
}

void CpuNetwork::begin_stage(const char* stage, const std::string& layer) {
  lap();
  stage_ = stage;
  layer_ = layer;
}

void CpuNetwork::voxelize(const model::ModelInput& in) {
  std::vector<FramePoints> frames;
  for (uint32_t t = 0; t < in.points.size(); ++t) frames.push_back({in.points[t], in.to_reference[t], t});
  voxels_ = cpu::voxelize_fast(frames, graph_.config.voxels);
  levels_ = {voxels_.sites};
  pools_.clear();
  owned_.clear();
  maps_.clear();
  map_inputs_.clear();
  map_pairs_.clear();
  submanifold_ids_.clear();
  inverse_ids_.clear();
  out_ = {};
  out_.sites = uint32_t(voxels_.sites.size());
}

void CpuNetwork::add_level(int level, const KernelShape& stride) {
  if (level + 1 != int(levels_.size())) throw Error("CpuNetwork: levels must be added in order");
  pools_.push_back(downsample_fast(levels_[level], stride));
  levels_.push_back(pools_.back().out);
}

CpuNetwork::MapId CpuNetwork::submanifold_map(int level, const KernelShape& kernel) {
  const auto key = std::make_pair(level, kernel.k);
  if (auto it = submanifold_ids_.find(key); it != submanifold_ids_.end()) return it->second;
  owned_.push_back(cpu::submanifold_map_fast(levels_.at(level), kernel));
  return submanifold_ids_[key] = add_map(owned_.back(), Eigen::Index(levels_[level].size()));
}

CpuNetwork::MapId CpuNetwork::pooling_map(int level, const KernelShape& stride) {
  const Downsample& d = pools_.at(level);
  if (d.stride.k != stride.k) throw Error("CpuNetwork: pooling stride differs from the level's");
  return add_map(d.map, Eigen::Index(levels_.at(level).size()));
}

CpuNetwork::MapId CpuNetwork::inverse_map(int level, const KernelShape& stride) {
  if (auto it = inverse_ids_.find(level); it != inverse_ids_.end()) return it->second;
  const Downsample& d = pools_.at(level);
  if (d.stride.k != stride.k) throw Error("CpuNetwork: inverse stride differs from the level's pooling");
  owned_.push_back(ref::inverse_map(d));
  return inverse_ids_[level] = add_map(owned_.back(), Eigen::Index(levels_.at(level + 1).size()));
}

// Each map's entries checked once against the level it gathers from; a conv whose input has that many
// rows skips the check (ref::ConvTerm::map_checked). The AVX2 convs' pair lists are built here too, once
// for all the convs that read the map.
CpuNetwork::MapId CpuNetwork::add_map(const KernelMap& map, Eigen::Index input_rows) {
  check_map_rows(map, input_rows);
  maps_.push_back(&map);
  map_inputs_.push_back(input_rows);
  map_pairs_.push_back(kernels_ == CpuKernels::avx2 ? map_pairs(map) : MapPairs{});
  return MapId(maps_.size() - 1);
}

// Slots are matrices sized by each conv; memory is returned by release_slot instead.
void CpuNetwork::allocate_slots(const model::SlotPlan&) { slots_.assign(graph_.slot_names.size(), RowMatrix()); }

void CpuNetwork::point_features(int slot) {
  slots_[slot] = voxel_features_fast(voxels_, graph_.config.voxels, graph_.vfe_w, graph_.vfe_b.data());
}

void CpuNetwork::conv(size_t step, MapId map) {
  const model::ConvStep& s = graph_.steps[step];
  const uint32_t n_out = uint32_t(levels_.at(s.level).size());
  if (n_out == 0) {
    slots_[s.output] = RowMatrix::Zero(0, s.cout);
    return;
  }
  std::vector<ConvTerm> terms;
  std::vector<const MapPairs*> pairs;
  for (size_t j = 0; j < s.inputs.size(); ++j) {
    const RowMatrix& x = slots_[s.inputs[j]];
    const bool identity = map == kIdentityMap;
    pairs.push_back(identity || map_pairs_.at(map).blocks.empty() ? nullptr : &map_pairs_.at(map));
    terms.push_back(
        {&x, identity ? nullptr : maps_.at(map), &s.weights[j], !identity && x.rows() == map_inputs_.at(map)});
  }
  const RowMatrix* residual = s.residual >= 0 ? &slots_[s.residual] : nullptr;
  slots_[s.output] =
      sparse_conv(terms, {s.bias.empty() ? nullptr : s.bias.data(), s.act, 0.01f, residual}, kernels_, pairs);
}

void CpuNetwork::point_head(uint32_t first, uint32_t count, int slot, bool /*keep_layers*/) {
  const model::ModelGraph& g = graph_;
  out_.pc0_site.assign(voxels_.point_site.begin() + first, voxels_.point_site.begin() + first + count);
  point_feats_ = point_features_fast(voxels_, graph_.config.voxels, graph_.vfe_w, graph_.vfe_b.data(), first, count);
  HeadOutput head = point_head_fast(point_feats_, out_.pc0_site, slots_[slot],
                                    {g.head_w1, g.head_b1, g.head_w2, g.head_b2}, kernels_);
  hidden_ = std::move(head.hidden);
  out_.residual.assign(head.residual.data(), head.residual.data() + head.residual.size());
}

std::optional<model::ModelOutput> CpuNetwork::finish(bool keep_layers) {
  lap();
  stage_.clear();
  if (keep_layers) {
    out_.layers["point features"] = point_feats_;
    for (size_t i = 0; i < slots_.size(); ++i) out_.layers[graph_.slot_names[i]] = std::move(slots_[i]);
    out_.layers["head hidden"] = hidden_;
  }
  slots_.clear();
  return std::move(out_);
}

model::ModelOutput run_flow4d_cpu(const model::ModelGraph& graph, const model::ModelInput& input, bool keep_layers,
                                  const StageTimer& timer) {
  CpuNetwork cpu(graph, timer);
  return model::run_network(graph, input, cpu, keep_layers);
}

}  // namespace flow4d::cpu
