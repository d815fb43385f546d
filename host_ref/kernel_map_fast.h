#pragma once
// The CPU executor's own kernel map builders: the results of the definitions in kernel_map.h, built the way
// the device builds them, for speed. KernelMapRefTest holds each equal to its definition.
#include "host_ref/kernel_map.h"

namespace flow4d::ref {

// ref::submanifold_map's table from an open-addressing hash of the site keys (host_ref/primitives.h's
// hash_key, linear probing) instead of std::unordered_map, half the queries (a centred kernel's offset
// K - 1 - k is offset k negated, so one lookup fills both entries) and the sites split over OpenMP threads
// (each mirrored entry has one writer).
KernelMap submanifold_map_fast(const SiteSet& sites, const KernelShape& kernel);

// The CPU executor's pooling: ref::downsample's result (the definition) without sorting the sites, as the
// device does it (src/ops/pooling_map.cpp): each site sets its parent's bit in an occupancy bitmap of the
// coarse grid, and a parent's row is its rank among the set bits. Grids whose bitmap would be large beside
// the site count take the definition itself.
Downsample downsample_fast(const SiteSet& sites, const KernelShape& stride);

}  // namespace flow4d::ref
