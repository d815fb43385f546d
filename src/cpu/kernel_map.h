#pragma once
// The CPU executor's own kernel map builders: the results of the definitions in kernel_map.h, built the way
// the device builds them, for speed. KernelMapRefTest holds each equal to its definition.
#include "host_ref/kernel_map.h"

namespace flow4d::cpu {

// The executor computes the definitions' results, in their vocabulary.
using namespace ref;

// ref::submanifold_map's table without a hash: a key is linear in the coordinates, so a neighbour through
// offset k has key + delta(k) wherever both lie in the grid, and as the sites' keys ascend so do their
// neighbours' keys; one cursor per offset walks the sorted keys forward to each target. Every entry is
// found where it is written, row by row, in blocks of sites split over OpenMP threads. (A hash with one
// lookup for each mirrored pair of offsets was 1.7 times slower: its probes and the mirrored writes land
// all over memory.)
KernelMap submanifold_map_fast(const SiteSet& sites, const KernelShape& kernel);

// The CPU executor's pooling: ref::downsample's result (the definition) without sorting the sites, as the
// device does it (src/ops/pooling_map.cpp): each site sets its parent's bit in an occupancy bitmap of the
// coarse grid, and a parent's row is its rank among the set bits. Grids whose bitmap would be large beside
// the site count take the definition itself.
Downsample downsample_fast(const SiteSet& sites, const KernelShape& stride);

}  // namespace flow4d::cpu
