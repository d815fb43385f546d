#include "ops/ground_segmentation.h"

#include <chrono>

#include "flow4d/error.h"
#include "vk/buffer.h"
#include "vk/kernel.h"
#include "vk/sequence.h"

namespace flow4d::ops {

namespace {

double gpu_ms(const vk::Sequence& seq) {
  double ms = 0;
  for (const auto& t : seq.timings()) ms += t.ns() * 1e-6;
  return ms;
}

// Step 4: the lowest ground point per cell on the device, the bands on the host, the labels on the device.
double refine(vk::Context& ctx, vk::Buffer& points, vk::Buffer& labels, uint32_t n, const ref::GroundParams& p,
              double& fit_ms) {
  const uint64_t cells = uint64_t(p.cells()) * p.cells();
  if (cells * 8 > ctx.limits().max_storage_buffer_range)
    throw Error("ground segmentation: too many refinement cells for this device");
  struct Push {
    uint32_t n;
    int32_t cells;
    float range, cell;
  };
  const Push push{n, int32_t(p.cells()), p.max_range, p.refine_cell};
  vk::Buffer lowest(ctx, cells * 4), bands(ctx, cells * 8);
  vk::Sequence first(ctx);
  first.set_stage("ground");
  first.fill(lowest, ref::kEmptyBin);
  first.dispatch_items(ctx.kernel(shaders::ground_cells), {points, labels, lowest}, push, n, "ground cells");
  first.run();
  const auto t0 = std::chrono::steady_clock::now();
  bands.upload(ref::cell_bands(lowest.download_as<uint32_t>(cells), p));
  fit_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  vk::Sequence second(ctx);
  second.set_stage("ground");
  second.dispatch_items(ctx.kernel(shaders::ground_refine), {points, labels, bands}, push, n, "ground refine");
  second.run();
  return gpu_ms(first) + gpu_ms(second);
}

}  // namespace

std::vector<uint8_t> segment_ground(vk::Context& ctx, std::span<const float> xyz, const ref::GroundParams& p,
                                    GroundTimes* times) {
  ref::check_params(p);  // before bins(), whose conversion is undefined for the values it refuses
  const uint64_t n = xyz.size() / 3, cells = uint64_t(p.segments) * p.bins();
  if (xyz.size() % 3) throw Error("ground segmentation: points must be N x 3 floats");
  if (n * 12 > ctx.limits().max_storage_buffer_range || cells * 4 > ctx.limits().max_storage_buffer_range)
    throw Error("ground segmentation: " + std::to_string(n) + " points exceed this device's largest binding");
  std::vector<uint8_t> out;
  if (n == 0) return out;
  const std::vector<float> boundaries = ref::segment_boundaries(p);
  vk::Buffer points(ctx, n * 12), bounds(ctx, boundaries.size() * 4), bin_of_point(ctx, n * 4), lowest(ctx, cells * 4);
  points.upload(xyz.data(), n * 12);
  bounds.upload(boundaries);
  struct BinPush {
    uint32_t n, segments, bins;
    float bin_size;
  };
  vk::Sequence bin(ctx);
  bin.set_stage("ground");
  bin.fill(lowest, ref::kEmptyBin);
  bin.dispatch_items(ctx.kernel(shaders::ground_bins), {points, bounds, bin_of_point, lowest},
                     BinPush{uint32_t(n), p.segments, p.bins(), p.bin_size}, uint32_t(n), "ground bins");
  bin.run();

  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<float> limits = ref::ground_limits(lowest.download_as<uint32_t>(cells), p);
  double fit_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();

  vk::Buffer limit(ctx, cells * 4), ground(ctx, n * 4);
  limit.upload(limits);
  vk::Sequence label(ctx);
  label.set_stage("ground");
  struct LabelPush {
    uint32_t n;
  };
  label.dispatch_items(ctx.kernel(shaders::ground_label), {points, bin_of_point, limit, ground}, LabelPush{uint32_t(n)},
                       uint32_t(n), "ground labels");
  label.run();
  double refine_ms = 0;
  if (p.cells() > 0) refine_ms = refine(ctx, points, ground, uint32_t(n), p, fit_ms);
  const std::vector<uint32_t> g = ground.download_as<uint32_t>(n);
  out.assign(g.begin(), g.end());
  if (times) *times = {gpu_ms(bin) + gpu_ms(label) + refine_ms, fit_ms};
  return out;
}

}  // namespace flow4d::ops
