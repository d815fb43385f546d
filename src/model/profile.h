#pragma once
// Where the time goes: GPU dispatch times (from timestamps) grouped by stage and by layer, host-measured
// transfers (and, for the CPU executor, every stage), peak device memory and device allocations; printed
// as a table or written as a Chrome trace (chrome://tracing, Perfetto).
#include <chrono>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "io/output_path.h"
#include "model/network.h"  // the stage names
#include "vk/context.h"
#include "vk/sequence.h"

namespace flow4d::model {

struct HostSpan {
  std::string stage, name;
  std::string layer;  // for per-layer tables (the CPU executor's convs)
  double ms = 0;
  double start_ms = 0;  // host clock, from the Profile's creation
};

struct Profile {
  std::vector<vk::DispatchTiming> dispatches;  // GPU, accumulated over samples
  std::vector<HostSpan> host;                  // transfers and other host-side work
  double wall_ms = 0;                          // end to end, host clock
  double record_ms = 0;                        // host time recording commands (vk::Sequence::recording_ms)
  uint64_t peak_device_bytes = 0;
  uint64_t first_allocations = 0, later_allocations = 0;  // device allocations: the first sample, the rest
  vk::Context::WorkCounts work;                           // commands and host waits, summed over samples
  // The 4D network's floating-point work, summed over samples: over real (input, output) pairs, and as
  // the Vulkan conv issues it (tiles of rows, host_ref/conv_tiles.h; 0 for the CPU executor).
  uint64_t real_flops = 0, issued_flops = 0;
  struct LayerFlops {
    uint64_t real = 0, issued = 0;
  };
  std::map<std::string, LayerFlops> layer_flops;  // the same per layer, summed over samples
  int samples = 0;
  int size_misses = 0;  // samples recorded again because a level outgrew its guessed size (VulkanNetwork)
  int replays = 0;      // samples that ran a kept command buffer instead of being recorded (VulkanNetwork)
  std::string device;
  std::map<std::string, std::string> conv_variants;  // layer -> the conv variant it ran, and its shape class
  std::string tuning;                                // where the variants came from

  std::chrono::steady_clock::time_point origin = std::chrono::steady_clock::now();
  double elapsed_ms() const {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - origin).count();
  }

  // GPU dispatches of a sequence, placed at `host_start_ms` on the host clock (or after the last
  // recorded dispatch, if later): the device's own clock only orders work within a submission.
  void add(const vk::Sequence& seq, double host_start_ms = 0);
  // A span of host work that just ended and took `ms`.
  void add_host(const std::string& stage, const std::string& name, double ms) {
    host.push_back({stage, name, {}, ms, elapsed_ms() - ms});
  }
  // The per-stage table, the slowest layers, and memory, as text.
  std::string table(size_t top_layers = 12) const;
  std::string layers_table(size_t top_layers) const;  // its slowest layers
  // Chrome trace-event JSON.
  void write_trace(const std::string& path, io::Existing existing) const;
};

// Per-stage GPU + host time in ms, per sample, in the order of kStage*.
std::vector<std::pair<std::string, double>> stage_times(const Profile& p);

}  // namespace flow4d::model
