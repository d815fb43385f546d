#pragma once
// Is this device computing the right thing? Every op family of the engine run on the device against its
// CPU definition, on a generated 5-frame LiDAR window, then the whole model (docs/principles.md,
// principle 1, lists the checks and their tolerances). `flow4d selftest` is this call. Part of flow4d::tools.
#include <cstdint>
#include <string>
#include <vector>
#include "flow4d/export.h"

namespace flow4d {

struct FLOW4D_API SelftestOptions {
  std::string device;       // index or name substring; empty: FLOW4D_DEVICE, else the best device
  uint32_t seed = 1;        // of the generated scene and weights
  bool av2_scale = false;   // about 100 k points a frame instead of a few thousand
  bool validation = false;  // with the Khronos validation layer (also FLOW4D_VALIDATION=1); errors fail the run
};

struct FLOW4D_API SelftestCheck {
  std::string op;       // e.g. "kernel map (3,3,3,1)"
  std::string size;     // what it ran on, e.g. "14,210 sites"
  std::string measure;  // how close it came, e.g. "identical" or "max rel 3.1e-07"
  bool pass = false;
  double gpu_ms = 0;  // from timestamps (a kernel's first use may include its pipeline compilation)
};

struct FLOW4D_API SelftestReport {
  std::string device, device_type;
  std::vector<SelftestCheck> checks;
  bool validation = false;  // the layer was on
  uint64_t validation_errors = 0, validation_warnings = 0;
  size_t failed = 0;  // checks failed, plus 1 for any validation error
  bool passed() const { return failed == 0; }
};

// A mismatch is a failed check, not an exception; device errors (no device, out of memory, a lost
// device) throw flow4d::Error.
FLOW4D_API SelftestReport selftest(const SelftestOptions& options = {});

}  // namespace flow4d
