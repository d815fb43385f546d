#include "model/profile.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "flow4d/error.h"
#include "io/output_path.h"

namespace flow4d::model {

void Profile::add(const vk::Sequence& seq, double host_start_ms) {
  const uint64_t after = dispatches.empty() ? 0 : dispatches.back().end_ns;
  const uint64_t base = std::max(after, uint64_t(std::max(0.0, host_start_ms) * 1e6));
  for (auto t : seq.timings()) {
    t.start_ns += base;
    t.end_ns += base;
    dispatches.push_back(std::move(t));
  }
}

std::vector<std::pair<std::string, double>> stage_times(const Profile& p) {
  const char* order[] = {kStageGround,  kStageWarp, kStageVoxelize, kStageMaps,
                         kStageNetwork, kStageHead, kStageTransfer};
  std::map<std::string, double> ms;
  for (const auto& d : p.dispatches) ms[d.stage] += d.ns() * 1e-6;
  for (const auto& h : p.host) ms[h.stage] += h.ms;
  const double per = p.samples > 0 ? 1.0 / p.samples : 1.0;
  std::vector<std::pair<std::string, double>> out;
  for (const char* s : order)
    if (ms.count(s)) out.push_back({s, ms[s] * per});  // stages this run recorded (the CPU has no "warp" of its own)
  for (const auto& [stage, v] : ms) {
    const std::string& name = stage;  // a structured binding cannot be captured before C++20's clang 16
    if (std::none_of(std::begin(order), std::end(order), [&](const char* o) { return name == o; }))
      out.push_back({name.empty() ? "other" : name, v * per});
  }
  return out;
}

std::string Profile::table(size_t top_layers) const {
  std::string out;
  char line[256];
  const double per = samples > 0 ? 1.0 / samples : 1.0;
  std::snprintf(line, sizeof line, "profile: %d sample(s) on %s (%s, ms per sample)\n", samples, device.c_str(),
                dispatches.empty() ? "host clock" : "GPU times from timestamps");
  out += line;
  double total = 0;
  const auto stages = stage_times(*this);
  for (const auto& [s, v] : stages) total += v;
  for (const auto& [s, v] : stages) {
    std::snprintf(line, sizeof line, "  %-16s %10.2f ms  %5.1f%%\n", s.c_str(), v, total > 0 ? 100 * v / total : 0.0);
    out += line;
  }
  std::snprintf(line, sizeof line, "  %-16s %10.2f ms\n", "total", total);
  out += line;
  std::snprintf(line, sizeof line, "  %-16s %10.2f ms  (host clock, all stages and waits)\n", "wall", wall_ms * per);
  out += line;
  if (record_ms > 0) {
    std::snprintf(line, sizeof line,
                  "  %-16s %10.2f ms  (host clock, first command to submit; pipelines built then included)\n",
                  "recording", record_ms * per);
    out += line;
  }
  if (!dispatches.empty()) {
    std::snprintf(line, sizeof line, "  peak device memory %.1f MiB; device allocations %llu for the first sample",
                  peak_device_bytes / double(1 << 20), (unsigned long long)first_allocations);
    out += line;
    if (samples > 1) {
      std::snprintf(line, sizeof line, ", %.1f per later one", double(later_allocations) / (samples - 1));
      out += line;
    }
    std::snprintf(line, sizeof line, "\n");
    out += line;
    std::snprintf(line, sizeof line,
                  "  per sample: %.0f dispatches, %.0f barriers, %.0f fills/copies, %.1f host waits\n",
                  double(work.dispatches) * per, double(work.barriers) * per, double(work.transfers) * per,
                  double(work.host_waits) * per);
    out += line;
    if (replays > 0) {
      std::snprintf(line, sizeof line, "  %d of %d sample(s) ran a kept command buffer (nothing recorded for them)\n",
                    replays, samples);
      out += line;
    }
    if (size_misses > 0) {
      std::snprintf(line, sizeof line,
                    "  %d sample(s) recorded twice: a level outgrew the size guessed from the sample before\n",
                    size_misses);
      out += line;
    }
  }
  if (real_flops) {
    std::snprintf(line, sizeof line, "  4D network: %.2f GFLOP over real pairs", real_flops * 1e-9 * per);
    out += line;
    if (issued_flops) {
      std::snprintf(line, sizeof line, ", %.2f issued (%.2fx; counted on the CPU from the same maps)",
                    issued_flops * 1e-9 * per, double(issued_flops) / double(real_flops));
      out += line;
    }
    out += "\n";
  }

  if (!tuning.empty()) out += "  conv variants: " + tuning + "\n";
  return out + layers_table(top_layers);
}

// The slowest layers: time, and for a conv its real GFLOP and their rate (the issued ones above it, as the
// device's tile walked them) and the variant that ran.
std::string Profile::layers_table(size_t top_layers) const {
  const double per = samples > 0 ? 1.0 / samples : 1.0;
  std::map<std::string, double> layers;
  for (const auto& d : dispatches)
    if (!d.layer.empty()) layers[d.layer] += d.ns() * 1e-6 * per;
  for (const auto& h : host)
    if (!h.layer.empty()) layers[h.layer] += h.ms * per;
  std::vector<std::pair<double, std::string>> sorted;
  for (const auto& [l, v] : layers) sorted.push_back({v, l});
  std::sort(sorted.rbegin(), sorted.rend());
  std::string out;
  char line[320];
  if (!sorted.empty()) {
    std::snprintf(line, sizeof line, "  slowest layers (of %zu):%s\n", sorted.size(),
                  layer_flops.empty() ? "" : "  ms, real GFLOP, real GFLOP/s, issued / real");
    out += line;
  }
  for (size_t i = 0; i < sorted.size() && i < top_layers; ++i) {
    const auto& [ms, name] = sorted[i];
    std::string work;
    if (auto f = layer_flops.find(name); f != layer_flops.end() && f->second.real > 0) {
      const double gflop = f->second.real * 1e-9 * per;
      std::snprintf(line, sizeof line, "  %6.2f %6.1f", gflop, ms > 0 ? gflop / (ms * 1e-3) : 0.0);
      work = line;
      if (f->second.issued) {
        std::snprintf(line, sizeof line, " %5.2fx", double(f->second.issued) / double(f->second.real));
        work += line;
      }
    }
    auto v = conv_variants.find(name);
    std::snprintf(line, sizeof line, "    %-48s %9.2f ms%s%s%s\n", name.c_str(), ms, work.c_str(),
                  v == conv_variants.end() ? "" : "  ", v == conv_variants.end() ? "" : v->second.c_str());
    out += line;
  }
  return out;
}

void Profile::write_trace(const std::string& path, io::Existing existing) const {
  using nlohmann::json;
  json events = json::array();
  events.push_back({{"name", "process_name"}, {"ph", "M"}, {"pid", 1}, {"args", {{"name", "flow4d " + device}}}});
  if (!dispatches.empty())  // the CPU executor has host spans only
    events.push_back({{"name", "thread_name"}, {"ph", "M"}, {"pid", 1}, {"tid", 1}, {"args", {{"name", "GPU"}}}});
  events.push_back({{"name", "thread_name"}, {"ph", "M"}, {"pid", 1}, {"tid", 2}, {"args", {{"name", "host"}}}});
  for (const auto& d : dispatches) {
    events.push_back({{"name", d.layer.empty() ? d.name : d.layer + " / " + d.name},
                      {"cat", d.stage.empty() ? "other" : d.stage},
                      {"ph", "X"},
                      {"pid", 1},
                      {"tid", 1},
                      {"ts", d.start_ns / 1000.0},
                      {"dur", d.ns() / 1000.0},
                      {"args", {{"stage", d.stage}, {"op", d.name}}}});
  }
  for (const auto& h : host)
    events.push_back({{"name", h.name},
                      {"cat", h.stage},
                      {"ph", "X"},
                      {"pid", 1},
                      {"tid", 2},
                      {"ts", h.start_ms * 1000},
                      {"dur", h.ms * 1000}});
  io::write_file_atomically(path, json{{"traceEvents", events}, {"displayTimeUnit", "ms"}}.dump(1), existing);
}

}  // namespace flow4d::model
