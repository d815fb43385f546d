#include "model/slot_plan.h"

#include <numeric>

#include "flow4d/error.h"

namespace flow4d::model {

uint64_t SlotPlan::total_bytes() const {
  return std::accumulate(buffer_bytes.begin(), buffer_bytes.end(), uint64_t(0));
}

SlotPlan plan_slots(const model::ModelGraph& g, const std::vector<uint32_t>& level_sites, bool share,
                    const std::vector<uint32_t>& value_bytes) {
  const size_t n_slots = g.slot_names.size();
  if (level_sites.size() < size_t(g.levels())) throw Error("plan_slots: site counts for every level needed");
  if (!value_bytes.empty() && value_bytes.size() != g.slot_names.size())
    throw Error("plan_slots: value sizes for every slot needed");
  auto bytes_of = [&](int slot) {
    const uint64_t value = value_bytes.empty() ? 4 : value_bytes[slot];
    return uint64_t(level_sites[g.slot_levels[slot]]) * g.slot_channels[slot] * value;
  };

  SlotPlan plan;
  plan.buffer_of_slot.assign(n_slots, -1);
  for (size_t s = 0; s < n_slots; ++s) plan.unshared_bytes += bytes_of(int(s));
  const std::vector<int> last = g.slot_last_use();

  std::vector<int> occupant;  // buffer -> slot living in it now, -1 when free
  auto place = [&](int slot, int step) {
    // Buffers whose slot was last read before this step are free again.
    for (int& o : occupant)
      if (o >= 0 && share && last[o] < step) o = -1;
    const uint64_t need = bytes_of(slot);
    int best = -1;  // the smallest free buffer that fits, else the largest free one (grown: adds the least)
    for (size_t b = 0; b < occupant.size(); ++b) {
      if (occupant[b] >= 0) continue;
      const uint64_t have = plan.buffer_bytes[b];
      if (best < 0) {
        best = int(b);
        continue;
      }
      const uint64_t cur = plan.buffer_bytes[best];
      const bool fits = have >= need, cur_fits = cur >= need;
      if ((fits && (!cur_fits || have < cur)) || (!fits && !cur_fits && have > cur)) best = int(b);
    }
    if (best < 0) {
      best = int(occupant.size());
      occupant.push_back(-1);
      plan.buffer_bytes.push_back(0);
    }
    occupant[best] = slot;
    plan.buffer_bytes[best] = std::max(plan.buffer_bytes[best], need);
    plan.buffer_of_slot[slot] = best;
  };

  place(g.input_slot, -1);
  for (size_t i = 0; i < g.steps.size(); ++i) place(g.steps[i].output, int(i));
  for (size_t s = 0; s < n_slots; ++s)
    if (plan.buffer_of_slot[s] < 0) throw Error("plan_slots: slot '" + g.slot_names[s] + "' is never written");
  return plan;
}

}  // namespace flow4d::model
