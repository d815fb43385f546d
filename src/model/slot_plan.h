#pragma once
// Memory plan for the 4D network's tensor slots (libspconv's habit: know the workspace before running).
// Once the site count of every level is known, each slot's size and lifetime (from its producing step to
// its last reader) are fixed, so slots whose lifetimes do not overlap can share one device buffer. The
// plan is computed on the host before anything is recorded, and the executor allocates exactly its buffers.
#include <cstdint>
#include <vector>

#include "model/graph.h"

namespace flow4d::model {

struct SlotPlan {
  std::vector<int> buffer_of_slot;  // slot -> buffer index
  std::vector<uint64_t> buffer_bytes;
  uint64_t total_bytes() const;
  uint64_t unshared_bytes = 0;  // what one buffer per slot would take
};

// `level_sites[l]`: sites at level l. With `share` false every slot gets its own buffer (the executor
// keeps every layer for --check). A slot is never placed in a buffer that a slot live at the same step
// uses: a step's inputs stay live while it writes its output. `value_bytes[s]`: bytes per value of slot s
// (empty: 4 everywhere).
SlotPlan plan_slots(const model::ModelGraph& graph, const std::vector<uint32_t>& level_sites, bool share,
                    const std::vector<uint32_t>& value_bytes = {});

}  // namespace flow4d::model
