#pragma once
// The CPU executor's own submanifold map builder: the table of ref::submanifold_map (kernel_map.h, the
// definition), built the way the device builds it, for speed: an open-addressing hash of the site keys
// (host_ref/primitives.h's hash_key, linear probing) instead of std::unordered_map, half the queries (a centred
// kernel's offset K - 1 - k is offset k negated, so one lookup fills both entries) and the sites split over
// OpenMP threads (each mirrored entry has one writer). KernelMapRefTest holds it equal to the definition.
#include "host_ref/kernel_map.h"

namespace flow4d::ref {

KernelMap submanifold_map_fast(const SiteSet& sites, const KernelShape& kernel);

}  // namespace flow4d::ref
