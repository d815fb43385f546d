#pragma once
// Kernel maps (rulebooks) of spconv 2.x semantics (docs/model.md §4), as dense out -> in tables.
#include <cstdint>
#include <vector>

#include "core/sparse.h"

namespace flow4d::ref {

using namespace core;

// Submanifold: output sites = input sites; output o reads input o + r - k/2 through offset r. Every kernel
// dimension must be odd (3,3,3,1), (1,1,1,3), (1,1,1,1), up to (3,3,3,3).
KernelMap submanifold_map(const SiteSet& sites, const KernelShape& kernel);
// Throws unless every dimension of `kernel` is 1 or 3.
void check_submanifold_kernel(const KernelShape& kernel);

// Strided conv with kernel = stride = s and no padding: output site floor(c / s); input c reaches it through
// offset c mod s, so each input feeds exactly one output.
struct Downsample {
  KernelShape stride;
  SiteSet out;                  // canonical order, grid (in - s) / s + 1 per axis
  KernelMap map;                // out -> in, K = stride volume
  std::vector<int32_t> parent;  // per input site: its output site (-1 if beyond the output grid)
  std::vector<int32_t> offset;  // per input site: its offset index r
};
Grid downsampled_grid(const Grid& in, const KernelShape& stride);
Downsample downsample(const SiteSet& sites, const KernelShape& stride);

// The inverse conv of a pooling: output rows are the pooling's input sites, in its order; row i reads its
// parent through offset r(i) and nothing else.
KernelMap inverse_map(const Downsample& down);

}  // namespace flow4d::ref
