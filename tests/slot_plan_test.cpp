// The memory plan of the 4D network's slots, checked against lifetimes recomputed here from the steps.
#include <gtest/gtest.h>

#include "flow4d/error.h"
#include "model/slot_plan.h"
#include "model/weights.h"

namespace flow4d {
namespace {

// [first step that writes, last step that reads] per slot, independently of ModelGraph::slot_last_use.
std::vector<std::pair<int, int>> lifetimes(const model::ModelGraph& g) {
  std::vector<std::pair<int, int>> life(g.slot_names.size(), {INT32_MAX, INT32_MIN});
  life[g.input_slot] = {-1, -1};
  for (int i = 0; i < int(g.steps.size()); ++i) {
    auto& o = life[g.steps[i].output];
    o = {std::min(o.first, i), std::max(o.second, i)};
    for (int in : g.steps[i].inputs) life[in].second = std::max(life[in].second, i);
  }
  life[g.output_slot].second = int(g.steps.size());  // the head reads it
  return life;
}

void expect_valid(const model::ModelGraph& g, const std::vector<uint32_t>& sites, const model::SlotPlan& p) {
  const auto life = lifetimes(g);
  ASSERT_EQ(p.buffer_of_slot.size(), g.slot_names.size());
  for (size_t a = 0; a < life.size(); ++a) {
    const int b = p.buffer_of_slot[a];
    ASSERT_GE(b, 0) << g.slot_names[a];
    ASSERT_LT(size_t(b), p.buffer_bytes.size());
    EXPECT_GE(p.buffer_bytes[b], uint64_t(sites[g.slot_levels[a]]) * g.slot_channels[a] * 4) << g.slot_names[a];
    for (size_t c = a + 1; c < life.size(); ++c) {
      if (p.buffer_of_slot[c] != b) continue;
      const bool disjoint = life[a].second < life[c].first || life[c].second < life[a].first;
      EXPECT_TRUE(disjoint) << g.slot_names[a] << " and " << g.slot_names[c] << " share a buffer while both live";
    }
  }
}

TEST(SlotPlanTest, SharedBuffersNeverHoldTwoLiveSlots) {
  for (uint32_t frames : {2u, 5u, 10u}) {
    model::ModelConfig cfg;
    cfg.voxels.frames = frames;
    const model::ModelGraph g = model::untrained_graph(cfg, 3);
    const std::vector<uint32_t> sites = {103773, 43290, 15832, 5352, 2652};  // the AV2 sample, 5 frames
    const model::SlotPlan shared = model::plan_slots(g, sites, true);
    SCOPED_TRACE(frames);
    expect_valid(g, sites, shared);
    EXPECT_LT(shared.total_bytes() * 2, shared.unshared_bytes) << "sharing should at least halve slot memory";
    EXPECT_LT(shared.buffer_bytes.size(), g.slot_names.size() / 4);

    const model::SlotPlan own = model::plan_slots(g, sites, false);
    expect_valid(g, sites, own);
    EXPECT_EQ(own.buffer_bytes.size(), g.slot_names.size()) << "every layer kept: one buffer per slot";
    EXPECT_EQ(own.total_bytes(), own.unshared_bytes);
  }
}

TEST(SlotPlanTest, EmptyAndTinyLevels) {
  model::ModelConfig cfg;
  const model::ModelGraph g = model::untrained_graph(cfg, 3);
  for (const std::vector<uint32_t>& sites :
       {std::vector<uint32_t>{0, 0, 0, 0, 0}, std::vector<uint32_t>{1, 1, 1, 1, 1}}) {
    const model::SlotPlan p = model::plan_slots(g, sites, true);
    expect_valid(g, sites, p);
    EXPECT_LE(p.total_bytes(), p.unshared_bytes);
  }
  EXPECT_THROW(model::plan_slots(g, {10, 5}, true), Error) << "a site count for every level is required";
}

}  // namespace
}  // namespace flow4d
