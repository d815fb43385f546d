#include "cpu/network_work.h"

#include <map>
#include <tuple>

#include "cpu/network.h"
#include "flow4d/error.h"
#include "host_ref/conv_tiles.h"

namespace flow4d::cpu {

std::vector<ConvWalk> uniform_walks(const model::ModelGraph& graph, ConvWalk walk) {
  return std::vector<ConvWalk>(graph.steps.size(), walk);
}

namespace {

// Pairs a conv over `m` issues when it walks as `w`, summed over the offset groups.
uint64_t walk_pairs(const KernelMap& m, const ConvWalk& w) {
  uint64_t n = 0;
  const bool sorted = w.mask_order && walks_in_mask_order(m.K);
  for (const OffsetGroup& group : offset_groups(m.K))
    n += issued_pairs(m, group, sorted ? conv_row_order(m, group) : std::vector<uint32_t>{}, w.tile);
  return n;
}

}  // namespace

NetworkWork network_work(const model::ModelGraph& g, const model::ModelInput& in, std::span<const ConvWalk> walks) {
  if (!walks.empty() && walks.size() != g.steps.size()) throw Error("network_work: one walk per step, or none");
  CpuNetwork cpu(g);
  cpu.voxelize(in);
  model::add_levels(g, cpu);
  const auto maps = model::step_maps(g, cpu);
  std::map<CpuNetwork::MapId, uint64_t> real;                                // per map
  std::map<std::tuple<CpuNetwork::MapId, uint32_t, bool>, uint64_t> issued;  // per map and walk
  NetworkWork work;
  work.step_real_flops.assign(g.steps.size(), 0);
  if (!walks.empty()) work.step_issued_flops.assign(g.steps.size(), 0);
  for (size_t i = 0; i < g.steps.size(); ++i) {
    const model::ConvStep& s = g.steps[i];
    uint64_t r = cpu.sites(s.level), n = r;  // the identity map: one pair per row, in any walk
    if (maps[i] != CpuNetwork::kIdentityMap) {
      const KernelMap& m = cpu.map(maps[i]);
      auto [rit, fresh] = real.try_emplace(maps[i]);
      if (fresh) rit->second = real_pairs(m);
      r = rit->second;
      if (!walks.empty()) {
        const auto key = std::make_tuple(maps[i], walks[i].tile, walks[i].mask_order);
        auto [iit, new_walk] = issued.try_emplace(key);
        if (new_walk) iit->second = walk_pairs(m, walks[i]);
        n = iit->second;
      }
    }
    for (int slot : s.inputs) {
      const uint64_t per_pair = 2ull * g.slot_channels[slot] * s.cout;
      work.step_real_flops[i] += r * per_pair;
      if (!walks.empty()) work.step_issued_flops[i] += n * per_pair;
    }
    work.real_flops += work.step_real_flops[i];
    if (!walks.empty()) work.issued_flops += work.step_issued_flops[i];
  }
  return work;
}

}  // namespace flow4d::cpu
