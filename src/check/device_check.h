#pragma once
// `flow4d selftest`: every op family of the engine run on the chosen device against its host_ref twin, on
// a generated LiDAR window, then the whole model. A user with a new GPU or driver learns in seconds
// whether it computes what the CPU reference computes, op by op, before trusting it with a log.
#include <cstdint>
#include <string>
#include <vector>

#include "vk/context.h"

namespace flow4d::check {

struct CheckResult {
  std::string op;       // e.g. "kernel map (3,3,3,1)"
  std::string size;     // what it ran on, e.g. "14,210 sites"
  std::string measure;  // what was compared and how close it came, e.g. "identical" or "max rel 3.1e-07"
  bool pass = false;
  double gpu_ms = 0;  // from timestamps
};

struct CheckOptions {
  uint32_t seed = 1;
  bool av2_scale = false;  // ~100 k points per frame instead of a few thousand
};

// Integer results must be identical; float results within 1e-5 relative to the output's scale (bitwise
// for the warp and the voxel means), and the model's flow within 1e-4 m. Never throws for a mismatch:
// a failing op is a result. Device errors (out of memory, a lost device) propagate as exceptions.
std::vector<CheckResult> run_device_checks(vk::Context& ctx, const CheckOptions& options = {});

}  // namespace flow4d::check
