#include "model/conv_tuning.h"

#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>

#include "flow4d/error.h"
#include "flow4d/version.h"
#include "io/cache_dir.h"
#include "io/output_path.h"
#include "model/profile.h"
#include "model/vulkan_network.h"
#include "vk/shader_registry.h"

namespace flow4d::model {

namespace {

using nlohmann::json;
constexpr const char* kFormat = "flow4d-conv-tuning-1";

// FNV-1a: the same value on every build and library (std::hash promises neither).
constexpr uint64_t kFnvOffset = 1469598103934665603ull, kFnvPrime = 1099511628211ull;

// Over the conv shader's SPIR-V: a rebuilt shader invalidates what was measured with the old one.
uint64_t conv_shader_hash() {
  uint64_t h = kFnvOffset;
  for (const shaders::EmbeddedShader& s : shaders::all())
    if (std::string_view(s.name) == "sparse_conv")
      for (size_t i = 0; i < s.word_count; ++i) h = (h ^ s.words[i]) * kFnvPrime;
  return h;
}

}  // namespace

std::string ConvShape::key() const {
  return "K" + std::to_string(K) + " c" + std::to_string(cin) + " o" + std::to_string(cout) + " n2^" +
         std::to_string(rows_log2);
}

ConvShape conv_shape(const ModelGraph& g, const ConvStep& s, uint32_t n_out) {
  ConvShape c;
  c.K = uint32_t(s.kernel.volume());
  for (int i : s.inputs) c.cin += g.slot_channels[size_t(i)];
  c.cout = s.cout;
  c.rows_log2 = n_out <= 1 ? 0 : uint32_t(std::bit_width(n_out - 1));
  return c;
}

ops::ConvVariant ConvTuning::variant(const ConvShape& shape) const {
  auto it = choice_.find(shape.key());
  return it == choice_.end() ? fallback_ : it->second;
}

size_t ConvTuning::non_default() const {
  return size_t(
      std::count_if(choice_.begin(), choice_.end(), [this](const auto& c) { return !(c.second == fallback_); }));
}

std::string device_key(const vk::Context& ctx) {
  const DeviceInfo& d = ctx.info();
  char hash[17];
  std::snprintf(hash, sizeof hash, "%016llx", static_cast<unsigned long long>(conv_shader_hash()));
  return d.name + " | " + std::to_string(d.vendor_id) + ":" + std::to_string(d.device_id) + " | " + d.driver_name +
         " " + d.driver_version + " | flow4d " + FLOW4D_VERSION_STRING + " conv " + hash;
}

ConvTuning ConvTuning::load(const std::string& path, const std::string& device, const ops::ConvVariant& fallback) {
  std::ifstream in(path);
  if (!in) throw Error("tuning file '" + path + "' cannot be read");
  ConvTuning t(fallback);
  try {
    const json j = json::parse(in);
    if (j.value("format", "") != kFormat) throw Error("it is not a flow4d conv tuning file");
    if (j.at("device").get<std::string>() != device)
      throw Error("it was measured on '" + j.at("device").get<std::string>() + "', not on this device and build ('" +
                  device + "')");
    for (const auto& [shape, name] : j.at("choices").items())
      t.choice_[shape] = ops::conv_variant_from_name(name.get<std::string>());
  } catch (const json::exception& e) {
    throw Error("tuning file '" + path + "' is unreadable: " + e.what());
  } catch (const Error& e) {
    throw Error("tuning file '" + path + "': " + e.what());
  }
  return t;
}

bool ConvTuning::is_tuning_file(const std::string& path) {
  std::ifstream in(path);
  const json j = json::parse(in, nullptr, false);
  return !j.is_discarded() && j.is_object() && j.value("format", "") == kFormat;
}

void ConvTuning::save(const std::string& path, const std::string& device) const {
  json j = {{"format", kFormat}, {"device", device}, {"choices", json::object()}};
  for (const auto& [shape, v] : choice_) j["choices"][shape] = v.name();
  const std::filesystem::path p(path);
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  io::write_file_atomically(path, j.dump(2) + "\n", io::Existing::replace);  // a cache: `tune` merges into it
}

std::string default_tuning_path(const vk::Context& ctx) {
  if (!ctx.runtime().tuning.empty()) return ctx.runtime().tuning;
  const uint64_t h = io::fnv1a(device_key(ctx));
  char name[64];
  std::snprintf(name, sizeof name, "tuning-%016llx.json", static_cast<unsigned long long>(h));
  return (std::filesystem::path(io::cache_directory(ctx.runtime())) / name).string();
}

ConvTuning load_default_tuning(const vk::Context& ctx) {
  const std::string path = default_tuning_path(ctx);
  const ops::ConvVariant fallback = ops::default_conv_variant(ctx);
  if (!std::filesystem::exists(path)) return ConvTuning(fallback);
  try {
    return ConvTuning::load(path, device_key(ctx), fallback);
  } catch (const Error& e) {
    std::fprintf(stderr, "flow4d: ignoring %s (run `flow4d tune` to measure again)\n", e.what());
    return ConvTuning(fallback);
  }
}

namespace {

// GPU ms of every conv step (by name) of one run with every conv forced to `forced`, or with `tuning`;
// `shapes` gets each step's shape class.
std::map<std::string, double> step_times(vk::Context& ctx, const ModelGraph& graph, const ModelInput& input,
                                         const ops::ConvVariant* forced, const ConvTuning* tuning,
                                         std::vector<std::string>& shapes) {
  Profile p;
  VulkanNetwork net(ctx, graph);
  net.set_profile(&p);
  if (forced) net.force_variant(*forced);
  net.set_tuning(tuning);
  net.run(input);
  shapes = net.step_shapes();
  std::map<std::string, double> ms;
  for (const vk::DispatchTiming& d : p.dispatches)
    if (d.stage == kStageNetwork && !d.layer.empty()) ms[d.layer] += d.ns() * 1e-6;
  return ms;
}

// step_times after an untimed run of the same configuration. A device that compiles a pipeline at its
// first dispatch would otherwise be timed compiling, and warming every variant once up front is not
// enough: llvmpipe drops its least recently used compiled shaders once a context holds too many
// instructions (LP_MAX_SHADER_INSTRUCTIONS), so after five variants had been warmed in turn the first
// timed round on the AV2 sample took 55-237 s for four of them, whose warm runs take 2.9-4 s.
std::map<std::string, double> warm_step_times(vk::Context& ctx, const ModelGraph& graph, const ModelInput& input,
                                              const ops::ConvVariant* forced, const ConvTuning* tuning,
                                              std::vector<std::string>& shapes) {
  step_times(ctx, graph, input, forced, tuning, shapes);
  return step_times(ctx, graph, input, forced, tuning, shapes);
}

double total_ms(const std::map<std::string, double>& ms) {
  double t = 0;
  for (const auto& [layer, v] : ms) t += v;
  return t;
}

// Per variant name, per step: the fastest time over the rounds.
using VariantTimes = std::map<std::string, std::vector<double>>;

VariantTimes time_variants(vk::Context& ctx, const ModelGraph& graph, const ModelInput& input, int repeats,
                           std::span<const ops::ConvVariant> variants, std::vector<std::string>& shapes,
                           const TuneReport& report) {
  VariantTimes best;
  for (int r = 0; r < repeats; ++r)
    for (const ops::ConvVariant& v : variants) {
      const std::map<std::string, double> ms = warm_step_times(ctx, graph, input, &v, nullptr, shapes);
      std::vector<double>& b = best[v.name()];
      b.resize(graph.steps.size(), std::numeric_limits<double>::infinity());
      for (size_t i = 0; i < graph.steps.size(); ++i) {
        auto it = ms.find(graph.steps[i].name);
        b[i] = std::min(b[i], it == ms.end() ? 0.0 : it->second);
      }
      if (report && r == 0) report(v, total_ms(ms));
    }
  return best;
}

ConvTuning fastest_per_shape(const VariantTimes& best, const std::vector<std::string>& shapes,
                             const ops::ConvVariant& fallback) {
  std::map<std::string, std::map<std::string, double>> total;  // shape -> variant -> ms over its convs
  for (const auto& [name, ms] : best)
    for (size_t i = 0; i < ms.size(); ++i) total[shapes.at(i)][name] += ms[i];
  ConvTuning t(fallback);
  const std::string standard = fallback.name();
  for (const auto& [shape, times] : total) {
    std::string fastest = standard;
    for (const auto& [name, ms] : times)
      if (ms < times.at(fastest)) fastest = name;
    if (times.at(fastest) > 0.95 * times.at(standard)) fastest = standard;  // within noise: keep the default
    t.choose_key(shape, ops::conv_variant_from_name(fastest));
  }
  return t;
}

ConvTuning uniform_tuning(const ops::ConvVariant& v, const std::vector<std::string>& shapes,
                          const ops::ConvVariant& fallback) {
  ConvTuning t(fallback);
  for (const std::string& s : shapes) t.choose_key(s, v);
  return t;
}

}  // namespace

TuneResult tune_convs(vk::Context& ctx, const ModelGraph& graph, const ModelInput& input, int repeats,
                      const TuneReport& report, std::span<const ops::ConvVariant> variants) {
  if (repeats < 1) throw Error("tune: repeats must be at least 1");
  if (variants.empty()) variants = ops::conv_variants();
  const ops::ConvVariant fallback = ops::default_conv_variant(ctx);
  if (std::find(variants.begin(), variants.end(), fallback) == variants.end())
    throw Error("tune: the variants must include this device's default, " + fallback.name());
  std::vector<std::string> shapes;
  const VariantTimes best = time_variants(ctx, graph, input, repeats, variants, shapes, report);
  TuneResult r;
  r.tuning = ConvTuning(fallback);
  r.per_shape = fastest_per_shape(best, shapes, fallback);
  double uniform_best = std::numeric_limits<double>::infinity();
  for (const auto& [name, ms] : best) {
    double t = 0;
    for (double v : ms) t += v;
    if (t < uniform_best) uniform_best = t, r.uniform = ops::conv_variant_from_name(name);
  }
  // End to end, alternating: default, per shape, uniform.
  const ConvTuning none(fallback), uniform = uniform_tuning(r.uniform, shapes, fallback);
  const ConvTuning* candidates[] = {&none, &r.per_shape, &uniform};
  double* results[] = {&r.default_ms, &r.per_shape_ms, &r.uniform_ms};
  for (double* m : results) *m = std::numeric_limits<double>::infinity();
  for (int k = 0; k < repeats; ++k)
    for (int c = 0; c < 3; ++c)
      *results[c] = std::min(*results[c], total_ms(warm_step_times(ctx, graph, input, nullptr, candidates[c], shapes)));
  r.chosen = "default";
  if (r.per_shape_ms < r.default_ms && r.per_shape_ms <= r.uniform_ms)
    r.chosen = "per shape", r.tuning = r.per_shape;
  else if (r.uniform_ms < r.default_ms)
    r.chosen = "uniform", r.tuning = uniform;
  return r;
}

}  // namespace flow4d::model
