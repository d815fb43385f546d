#pragma once
// Measuring the conv variants on this device and keeping the fastest per conv shape in the device's tuning
// file, which every later Engine on the device reads (docs/principles.md, principle 7). `flow4d tune` is
// this call. Part of flow4d::tools.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>
#include "flow4d/export.h"

namespace flow4d {

struct FLOW4D_API TuneOptions {
  std::string device;         // index or name substring; empty: FLOW4D_DEVICE, else the best device
  std::string input;          // time on this OpenSceneFlow log (empty: a generated scene of `scale`)
  uint32_t target = 0;        // input: the target frame (pc0) of the window
  std::string scale = "av2";  // generated scene: av2 or tiny
  std::string weights;        // time this model's layout (empty: the released one, frames, block)
  uint32_t frames = 5;        // frames of the model timed, 2 .. 10
  std::string block = "STDB-P";
  int repeats = 2;                    // runs per variant; each conv keeps its fastest
  std::string out;                    // tuning file (empty: FLOW4D_TUNING, else the device's in ~/.cache/flow4d)
  std::vector<std::string> variants;  // time only these (and the device's default); empty: every variant
};

struct FLOW4D_API TuneShape {
  std::string shape;    // the conv shape class
  std::string fastest;  // the variant fastest for it alone
  std::string kept;     // the one written: fastest where that holds end to end, else the default
};

struct FLOW4D_API TuneReport {
  std::string device, path;                                 // where the tuning was written
  std::string fallback;                                     // the device's default variant
  double default_ms = 0, per_shape_ms = 0, uniform_ms = 0;  // the 4D network, fastest of the repeats
  std::string uniform;                                      // the one variant fastest everywhere
  std::string chosen;                                       // what the run keeps, in words
  std::vector<TuneShape> shapes;
  size_t measured = 0, not_default = 0, in_file = 0;  // shape classes measured now, off the default, in the file
};

// Told each variant's end-to-end time as it is measured (`is_default`: the device's default).
using TuneProgressFn = std::function<void(const std::string& variant, double network_ms, bool is_default)>;

// Shapes measured before (on other inputs) are kept and those measured now replaced; a tuning file of
// another device or build is started afresh; any other file at the path is not replaced (an error).
// `note` hears what is about to be timed and such decisions. Throws flow4d::Error on a bad option
// before any work.
FLOW4D_API TuneReport tune(const TuneOptions& options, const TuneProgressFn& progress = {},
                           const std::function<void(const std::string&)>& note = {});

}  // namespace flow4d
