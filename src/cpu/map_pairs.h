#pragma once
// A kernel map's (output row, input row) pairs grouped the way the CPU executor's AVX2 conv walks them:
// per block of kConvBlockRows output rows, per offset, in row order. Finding them in the table costs a
// look at every (row, offset) entry, most of them missing neighbours, each a branch that is hard to
// predict; for the 16-channel convs that was as much as their arithmetic. Built once per map, the lists
// serve every conv that reads the map (CpuNetwork keeps them with its maps).
#include <cstdint>
#include <vector>

#include "host_ref/sparse_conv.h"  // kConvBlockRows

namespace flow4d::cpu {

// The executor computes the definitions' results, in their vocabulary.
using namespace ref;

struct MapPairs {
  struct Block {
    std::vector<uint32_t> begin;  // K + 1: offset k's pairs are [begin[k], begin[k + 1])
    std::vector<int32_t> out, in;
  };
  uint32_t n_out = 0, K = 0;
  std::vector<Block> blocks;
};

MapPairs map_pairs(const KernelMap& m);

}  // namespace flow4d::cpu
