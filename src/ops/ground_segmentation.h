#pragma once
// Ground segmentation on the device (shaders/ground_bins.comp, ground_label.comp), the twin of
// host_ref/ground_segmentation.h: binning, labelling and the per-point parts of the refinement on the GPU,
// the per-segment line fits and the per-cell bands between them on the host with the CPU definition's own
// code. Four submissions (the fits need the lowest z per bin, the bands the lowest z per cell).
#include <cstdint>
#include <span>
#include <vector>

#include "host_ref/ground_segmentation.h"
#include "vk/context.h"

namespace flow4d::ops {

struct GroundTimes {
  double gpu_ms = 0;  // both submissions' dispatches
  double fit_ms = 0;  // the line fits on the host
};

std::vector<uint8_t> segment_ground(vk::Context& ctx, std::span<const float> xyz, const ref::GroundParams& params,
                                    GroundTimes* times = nullptr);

}  // namespace flow4d::ops
