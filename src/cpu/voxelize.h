#pragma once
// The CPU executor's voxelization: ref::voxelize's result bit for bit (the definition, host_ref/voxelize.h)
// without sorting the points. VoxelizeRefTest holds the two equal.
#include "host_ref/voxelize.h"

namespace flow4d::cpu {

// The executor computes the definitions' results, in their vocabulary.
using namespace ref;

// Each valid point sets its cell's bit in an occupancy bitmap of the grid; a site is a set bit, in key
// order, and a point's site is its cell's rank among the set bits. Points are then placed by a counting
// sort over their sites in ascending point order, which is the definition's order within a site, so the
// means sum the same floats in the same order. Grids whose bitmap would be large beside the point count
// take the definition itself.
Voxelization voxelize_fast(std::span<const FramePoints> frames, const VoxelSpec& spec);

}  // namespace flow4d::cpu
