#pragma once
// Ground segmentation by line fits in polar bins (Himmelsbach et al., "Fast segmentation of 3D point
// clouds for ground vehicles", IV 2010), for sweeps that come without a ground mask. The x-y plane around
// the origin of the points' frame (the sensor, or the vehicle it is mounted on) is cut into angular
// segments and each segment into range bins; the lowest point of each bin is its prototype; along each
// segment, lines are fitted through consecutive prototypes while they stay flat and straight; lines that
// continue the ground (from the expected height near the origin outwards) are ground; a point is ground
// when it lies at most `threshold` above the ground line of its bin.
//
// Four steps: binning (per point: its bin, and the lowest z per bin), the line fits (per segment,
// sequential; on the host in both the CPU and the GPU path, so both decide with the same float64
// arithmetic), labelling (per point), and a refinement in square cells that follows the ground's local
// height (a lowest point per cell, a median over the neighbourhood on the host, a band per point). Binning and labelling use only exactly rounded float32
// operations and comparisons, so the GPU path matches the CPU bit for bit.
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include "flow4d/ground.h"

namespace flow4d::ref {

using flow4d::GroundParams;

// The one check of GroundParams (flow4d::check_ground_params is its public name): throws flow4d::Error,
// naming the field, its value, the limit and what to change, unless every field is finite and in its range
// and the grids the sizes imply stay small (range bins per segment, segments x bins, refinement cells).
// segment_boundaries runs it, so both the CPU and the GPU path check before they allocate a grid.
void check_params(const GroundParams& p);

// The unit vectors (cos, sin) of the segment boundaries at -pi + 2 pi j / M, as float32 pairs.
std::vector<float> segment_boundaries(const GroundParams& p);

// z as an unsigned key that sorts like the float (for the lowest z per bin); kEmptyBin: no point.
inline constexpr uint32_t kEmptyBin = 0xffffffffu;
uint32_t ordered_key(float z);
float from_ordered_key(uint32_t key);

// Step 1: each point's bin (segment * bins + range bin), or -1 (non-finite, at the origin, beyond
// max_range); and the lowest z's key per bin.
struct GroundBins {
  std::vector<int32_t> bin_of_point;
  std::vector<uint32_t> lowest;  // segments * bins keys
};
int32_t ground_bin(float x, float y, const GroundParams& p, std::span<const float> boundaries);
GroundBins ground_bins(std::span<const float> xyz, const GroundParams& p);

// Step 2: per bin, the highest z a ground point may have (-inf: no ground line reaches the bin).
std::vector<float> ground_limits(std::span<const uint32_t> lowest, const GroundParams& p);

// Step 3: ground[i] = bin >= 0 and z <= limit[bin].
std::vector<uint8_t> ground_labels(std::span<const float> xyz, std::span<const int32_t> bin_of_point,
                                   std::span<const float> limits);

// Step 4, the refinement in cells (GroundParams::refine_cell): each point's cell (-1: outside the grid of
// cells() x cells() around the origin), the lowest z's key per cell over the points `labels` call ground,
// then per cell the band [low, high] a ground point must lie in (NaN: the cell keeps the labels), and the
// labels inside the bands.
int32_t refine_cell_of(float x, float y, const GroundParams& p);
std::vector<uint32_t> cell_lowest(std::span<const float> xyz, std::span<const uint8_t> labels, const GroundParams& p);
std::vector<float> cell_bands(std::span<const uint32_t> lowest, const GroundParams& p);  // 2 per cell
std::vector<uint8_t> refine_labels(std::span<const float> xyz, std::span<const uint8_t> labels,
                                   std::span<const float> bands, const GroundParams& p);

// All four steps.
std::vector<uint8_t> segment_ground(std::span<const float> xyz, const GroundParams& p = {});

}  // namespace flow4d::ref
