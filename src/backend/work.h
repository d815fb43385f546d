#pragma once
// --profile's GFLOP: the network's maps rebuilt on the CPU after a sample (outside its timings), the pairs
// they hold and, where a backend walks its convs in tiles, the pairs it issued.
#include <span>

#include "cpu/network_work.h"
#include "model/profile.h"

namespace flow4d::backend {

void add_network_work(model::Profile& profile, const model::ModelGraph& graph, const model::ModelInput& in,
                      std::span<const cpu::ConvWalk> walks = {});

}  // namespace flow4d::backend
