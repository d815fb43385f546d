#pragma once
// Which conv variant (ops::ConvVariant: layout, rows per invocation, workgroup size, row order) each conv shape
// runs on this device, chosen by measuring them (docs/principles.md, principle 7): `flow4d tune` times every
// variant on a real sample, keeps the fastest per shape class, and writes the choice to a file per device
// and driver that later runs read. A shape the file does not name runs the device's default variant.
#include <cstdint>
#include <functional>
#include <map>
#include <span>
#include <string>

#include "model/graph.h"
#include "model/window_input.h"
#include "ops/sparse_conv.h"
#include "vk/context.h"

namespace flow4d::model {

// The class a conv is tuned for: kernel offsets, input channels (all terms), output channels, and the
// power of two its output rows round up to.
struct ConvShape {
  uint32_t K = 1, cin = 0, cout = 0, rows_log2 = 0;
  std::string key() const;  // e.g. "K27 c64 o64 n2^17"
};
ConvShape conv_shape(const ModelGraph& g, const ConvStep& s, uint32_t n_out);

class ConvTuning {
 public:
  // `fallback`: what a shape without a choice runs (ops::default_conv_variant of the device).
  ConvTuning() = default;
  explicit ConvTuning(const ops::ConvVariant& fallback) : fallback_(fallback) {}
  // The variant chosen for `shape`, or the fallback.
  ops::ConvVariant variant(const ConvShape& shape) const;
  const ops::ConvVariant& fallback() const { return fallback_; }
  void choose(const ConvShape& shape, const ops::ConvVariant& v) { choose_key(shape.key(), v); }
  void choose_key(const std::string& shape_key, const ops::ConvVariant& v) { choice_[shape_key] = v; }
  size_t size() const { return choice_.size(); }
  // Shape classes whose variant is not the fallback.
  size_t non_default() const;
  const std::map<std::string, ops::ConvVariant>& choices() const { return choice_; }

  // A tuning file of this device (its key: device_key). Throws a clear error for a file that is not one,
  // or one written for another device, driver or engine version (its choices would not apply).
  static ConvTuning load(const std::string& path, const std::string& device, const ops::ConvVariant& fallback = {});
  // Whether `path` holds a tuning file (of any device): what `flow4d tune` may replace.
  static bool is_tuning_file(const std::string& path);
  // Written under a temporary name, then renamed.
  void save(const std::string& path, const std::string& device) const;

 private:
  std::map<std::string, ops::ConvVariant> choice_;
  ops::ConvVariant fallback_;
};

// What a tuning file is valid for: the device, its driver and this engine's version.
std::string device_key(const vk::Context& ctx);
// $FLOW4D_TUNING if set, else $XDG_CACHE_HOME (or ~/.cache)/flow4d/tuning-<device hash>.json.
std::string default_tuning_path(const vk::Context& ctx);
// The tuning of this device from default_tuning_path (falling back to ops::default_conv_variant), or
// none when there is no file yet. A file that
// cannot be used is reported on stderr and ignored (it holds derived data: running untuned is still
// correct).
ConvTuning load_default_tuning(const vk::Context& ctx);

// What tuning measured and chose.
struct TuneResult {
  ConvTuning tuning;         // the choice (empty: the default everywhere was fastest)
  ConvTuning per_shape;      // the fastest variant of each shape class, measured conv by conv
  ops::ConvVariant uniform;  // the fastest single variant for the whole network
  double default_ms = 0, per_shape_ms = 0, uniform_ms = 0;  // 4D network GPU time, verified end to end
  std::string chosen;                                       // "per shape", "uniform" or "default"
};
// Times every variant on `input` (`repeats` rounds over all variants, each conv keeping its fastest time;
// rounds interleave the variants, so a machine's drift touches them alike). Two candidates come of it: per
// shape class the variant whose convs took least (the default unless another is 5% faster), and the one
// variant fastest for the whole network. Both are then run end to end against the default, alternating,
// and the fastest of the three is chosen: a choice made conv by conv is only kept where the whole network
// confirms it. Every timed run follows an untimed one of the same configuration (a device that compiles
// at the first dispatch, and may drop compiled shaders, is not timed compiling). `report` hears each
// variant's 4D-network time in the first round.
using TuneReport = std::function<void(const ops::ConvVariant&, double network_ms)>;
// `variants` (the default among them) limits the search; empty: every variant.
TuneResult tune_convs(vk::Context& ctx, const ModelGraph& graph, const ModelInput& input, int repeats = 2,
                      const TuneReport& report = {}, std::span<const ops::ConvVariant> variants = {});

}  // namespace flow4d::model
