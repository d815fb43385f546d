#pragma once
// Counting the 4D network's work on an input: the pairs its convs multiply, and those a tiled walk issues.
#include <cstdint>
#include <span>
#include <vector>

#include "model/graph.h"
#include "model/network.h"

namespace flow4d::cpu {

// How a conv visits its output rows (the Vulkan conv's walk, conv_tiles.h): in tiles of `tile` rows, in
// the offset-mask order where `mask_order` and walks_in_mask_order(K) say so, else in their natural order.
struct ConvWalk {
  uint32_t tile = 0;
  bool mask_order = false;
};
// The same walk for every step of the graph.
std::vector<ConvWalk> uniform_walks(const model::ModelGraph& graph, ConvWalk walk);

// Floating-point operations of the 4D network on this input: over real (input, output) pairs, and those
// issued when step i walks as walks[i] (no walks: issued is not counted).
struct NetworkWork {
  uint64_t real_flops = 0, issued_flops = 0;
  std::vector<uint64_t> step_real_flops, step_issued_flops;  // per graph step (issued: empty without walks)
};
NetworkWork network_work(const model::ModelGraph& graph, const model::ModelInput& input,
                         std::span<const ConvWalk> walks = {});

}  // namespace flow4d::cpu
