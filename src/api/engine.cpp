// flow4d::Engine: one model on one executor, predicting a window at a time.
#include "flow4d/engine.h"

#include <chrono>
#include <cmath>
#include <cstdio>

#include "api/model_data.h"
#include "flow4d/error.h"
#include "cpu/network.h"
#include "cpu/network_work.h"
#include "host_ref/ground_segmentation.h"
#include "cpu/row_gemm.h"
#include "ops/conv_order.h"
#include "ops/ground_segmentation.h"
#include "ops/sparse_conv.h"
#include "model/layer_check.h"
#include "model/profile.h"
#include "model/vulkan_network.h"

namespace flow4d {

const char* to_string(Backend b) {
  switch (b) {
    case Backend::Vulkan: return "vulkan";
    case Backend::Cpu: return "cpu";
    case Backend::PoseFlow: return "pose";
  }
  return "?";
}

Backend backend_from_string(const std::string& name) {
  for (Backend b : {Backend::Vulkan, Backend::Cpu, Backend::PoseFlow})
    if (name == to_string(b)) return b;
  throw Error("unknown backend '" + name + "' (vulkan, cpu or pose)");
}

const char* to_string(Precision p) { return p == Precision::FP16 ? "fp16" : "fp32"; }

Precision precision_from_string(const std::string& name) {
  for (Precision p : {Precision::FP32, Precision::FP16})
    if (name == to_string(p)) return p;
  throw Error("unknown precision '" + name + "' (fp32 or fp16)");
}

namespace {
// Which kernels the CPU executor's convs run (cpu/row_gemm.h): they differ in speed and rounding.
std::string cpu_executor_name() { return std::string("CPU executor (") + cpu::cpu_kernels_name(cpu::cpu_kernels()) + " kernels)"; }

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Per-stage times of what `p` recorded after the first `dispatches` dispatches and `host` host spans.
std::vector<StageTime> stages_since(const model::Profile& p, size_t dispatches, size_t host) {
  model::Profile one;
  one.dispatches.assign(p.dispatches.begin() + ptrdiff_t(dispatches), p.dispatches.end());
  one.host.assign(p.host.begin() + ptrdiff_t(host), p.host.end());
  one.samples = 1;
  std::vector<StageTime> out;
  for (const auto& [stage, ms] : model::stage_times(one)) out.push_back({stage, ms});
  return out;
}

std::vector<model::LogFrame> model_frames(std::span<const FrameView> window, const EngineOptions& o, uint32_t frames) {
  if (window.size() != frames)
    throw Error("the model takes windows of " + std::to_string(frames) + " frames, got " + std::to_string(window.size()));
  std::vector<model::LogFrame> out;
  for (size_t f = 0; f < window.size(); ++f) {
    const FrameView& v = window[f];
    const std::string which = "frame " + std::to_string(f) + (v.timestamp.empty() ? "" : " (" + v.timestamp + ")");
    if (v.points.size() % 3) throw Error(which + ": points must be N x 3 floats, got " + std::to_string(v.points.size()) + " values");
    if (v.size() > o.max_points)
      throw Error(which + " has " + std::to_string(v.size()) + " points, more than max_points = " + std::to_string(o.max_points) +
                  " (flow4d infer --max-points)");
    out.push_back({v.points, v.ground, v.pose});
  }
  return out;
}

// Most points outside the range usually means the points are in another frame than the weights expect
// (sensor against vehicle frame): the prediction would be ego motion for nearly everything.
std::optional<std::string> range_warning(const FrameView& pc0, const ModelInfo& m) {
  size_t inside = 0, considered = 0;
  for (size_t i = 0; i < pc0.size(); ++i) {
    if (!pc0.ground.empty() && pc0.ground[i]) continue;
    ++considered;
    bool in = true;
    for (int a = 0; a < 3; ++a) in = in && pc0.points[3 * i + a] >= m.range_min[a] && pc0.points[3 * i + a] < m.range_max[a];
    inside += in;
  }
  if (considered == 0 || 2 * inside >= considered) return std::nullopt;
  char text[400];
  std::snprintf(text, sizeof text,
                "only %.1f%% of frame %s's non-ground points lie inside the model's range (z %.1f .. %.1f m): are the points "
                "in the frame the weights expect (sensor or vehicle; see --extrinsic / --z-offset)?",
                100.0 * double(inside) / double(considered), pc0.timestamp.c_str(), m.range_min[2], m.range_max[2]);
  return std::string(text);
}

}  // namespace

struct Engine::Impl {
  Model model;
  EngineOptions options;
  std::unique_ptr<vk::Context> ctx;
  std::unique_ptr<model::VulkanNetwork> vulkan;
  model::Profile profile;
  model::ConvTuning tuning;  // the device's, from `flow4d tune` (empty: default variants)

  const model::Flow4DGraph& graph() const { return model.data().graph; }
  model::ModelOutput run(const model::ModelInput& in);
  // --profile's GFLOP: the maps rebuilt on the CPU, after the sample (outside its timings); issued as each
  // Vulkan conv walked its rows (its variant's tile, its order), none for the CPU executor.
  void count_work(const model::ModelInput& in) {
    std::vector<cpu::ConvWalk> walks;
    if (vulkan)
      for (size_t i = 0; i < vulkan->step_variants().size(); ++i) {
        const ops::ConvVariant& v = vulkan->step_variants()[i];
        walks.push_back({ops::conv_skip_rows(v, graph().steps[i].cout, ctx->info().subgroup_size),
                         v.ordered && ops::conv_row_orders_enabled()});
      }
    const cpu::NetworkWork w = cpu::network_work(graph(), in, walks);
    profile.real_flops += w.real_flops;
    profile.issued_flops += w.issued_flops;
    for (size_t i = 0; i < graph().steps.size(); ++i) {
      model::Profile::LayerFlops& l = profile.layer_flops[graph().steps[i].name];
      l.real += w.step_real_flops[i];
      if (!w.step_issued_flops.empty()) l.issued += w.step_issued_flops[i];
    }
  }
  // GroundMode::Auto: every frame's mask, on the engine's device, timed as the "ground" stage.
  std::vector<std::vector<uint8_t>> segment_ground(std::span<const FrameView> window);
  void check(const model::ModelInput& in, const model::ModelOutput& out, std::span<const float> pc0, Prediction& p);
};

model::ModelOutput Engine::Impl::run(const model::ModelInput& in) {
  if (options.backend == Backend::PoseFlow) {
    model::ModelOutput out;
    out.pc0_site.assign(in.pc0_kept.size(), -1);
    out.residual.assign(3 * in.pc0_kept.size(), 0.0f);
    return out;
  }
  if (vulkan) {
    vulkan->set_profile(options.profile ? &profile : nullptr);
    model::ModelOutput out = model::run_network(graph(), in, *vulkan, options.check);
    if (options.profile) count_work(in);
    return out;
  }
  const auto t0 = std::chrono::steady_clock::now();
  cpu::StageTimer timer;
  if (options.profile)
    timer = [this](const std::string& stage, const std::string& layer, double ms) {
      profile.add_host(stage, layer.empty() ? stage : layer, ms);
      profile.host.back().layer = layer;
    };
  model::ModelOutput out = cpu::run_flow4d_cpu(graph(), in, false, timer);
  if (options.profile) {
    profile.wall_ms += ms_since(t0);
    profile.samples += 1;
    profile.device = cpu_executor_name();
    count_work(in);
  }
  return out;
}

std::vector<std::vector<uint8_t>> Engine::Impl::segment_ground(std::span<const FrameView> window) {
  std::vector<std::vector<uint8_t>> masks;
  for (const FrameView& f : window) {
    const auto t0 = std::chrono::steady_clock::now();
    ops::GroundTimes t;
    masks.push_back(ctx ? ops::segment_ground(*ctx, f.points, options.ground_params, &t) : ref::segment_ground(f.points, options.ground_params));
    if (options.profile) profile.add_host(model::kStageGround, "ground segmentation", ctx ? t.gpu_ms + t.fit_ms : ms_since(t0));
  }
  return masks;
}

void Engine::Impl::check(const model::ModelInput& in, const model::ModelOutput& out, std::span<const float> pc0,
                         Prediction& p) {
  const model::ModelOutput ref_out = cpu::run_flow4d_cpu(graph(), in, true);
  const model::SceneFlow ref_flow = model::compose_flow(pc0, in, ref_out);
  CheckReport report;
  report.flow_max_abs = model::max_abs_diff(p.flow, ref_flow.flow);
  report.passed = report.flow_max_abs <= options.check_tolerance;
  for (const auto& l : model::compare_layers(graph(), out, ref_out)) report.layers.push_back({l.name, l.values, l.max_abs, l.max_rel});
  p.check = std::move(report);
}

Engine::Engine(const Model& model, const EngineOptions& options) : impl_(std::make_unique<Impl>(Impl{model, options, {}, {}, {}, {}})) {
  if (options.check_tolerance < 0 || std::isnan(options.check_tolerance)) throw Error("the check tolerance must be >= 0");
  if (options.precision != Precision::FP32 && options.backend != Backend::Vulkan)
    throw Error(std::string("precision ") + to_string(options.precision) + " is a Vulkan path; the " +
                to_string(options.backend) + " backend runs fp32");
  if (options.backend == Backend::Vulkan) {
    impl_->ctx = std::make_unique<vk::Context>(vk::ContextOptions{.device = options.device, .validation = options.validation});
    impl_->vulkan = std::make_unique<model::VulkanNetwork>(*impl_->ctx, impl_->graph(), options.precision == Precision::FP16);
    const std::string path = model::default_tuning_path(*impl_->ctx);
    impl_->tuning = options.tuned ? model::load_default_tuning(*impl_->ctx) : model::ConvTuning(ops::default_conv_variant(*impl_->ctx));
    impl_->vulkan->set_tuning(&impl_->tuning);
    const std::string fallback = impl_->tuning.fallback().name();
    impl_->profile.tuning = impl_->tuning.size() ? "tuned: " + std::to_string(impl_->tuning.non_default()) + " of " + std::to_string(impl_->tuning.size()) +
                                                       " measured shape classes run a variant other than this device's default " + fallback + " (" + path + ")"
                            : options.tuned ? "this device's default " + fallback + " (no tuning at " + path + "; `flow4d tune` measures them)"
                                            : "this device's default " + fallback + " (tuning not read)";
  }
  impl_->profile.device = device_name();
}

Engine::~Engine() = default;
Engine::Engine(Engine&&) noexcept = default;
Engine& Engine::operator=(Engine&&) noexcept = default;

Prediction Engine::predict(std::span<const FrameView> window) {
  Impl& m = *impl_;
  std::vector<model::LogFrame> frames = model_frames(window, m.options, m.graph().config.num_frames());
  const FrameView& pc0 = window[window.size() - 2];
  Prediction p;
  p.timestamp = pc0.timestamp;
  size_t not_finite = 0;
  for (size_t i = 0; i < pc0.size(); ++i)
    not_finite += !(std::isfinite(pc0.points[3 * i]) && std::isfinite(pc0.points[3 * i + 1]) && std::isfinite(pc0.points[3 * i + 2]));
  if (not_finite)
    p.warnings.push_back("frame " + pc0.timestamp + " has " + std::to_string(not_finite) +
                         " point(s) with non-finite coordinates: they stay out of the network and get NaN flow");

  const size_t dispatches = m.profile.dispatches.size(), host = m.profile.host.size();
  std::vector<std::vector<uint8_t>> masks;
  if (m.options.ground == GroundMode::Auto) masks = m.segment_ground(window);
  for (size_t f = 0; f < frames.size(); ++f)
    frames[f].ground = m.options.ground == GroundMode::Auto ? std::span<const uint8_t>(masks[f])
                       : m.options.ground == GroundMode::None ? std::span<const uint8_t>() : frames[f].ground;
  const model::ModelInput in = model::prepare_input(frames, m.graph().config);
  const model::ModelOutput out = m.run(in);
  p.sites = out.sites;
  if (m.options.backend != Backend::PoseFlow && out.sites == 0)
    p.warnings.push_back("no point of frame " + pc0.timestamp + "'s window is inside the model's range; flow is ego motion only");
  else if (m.options.backend != Backend::PoseFlow)
    if (auto w = range_warning({pc0.points, pc0.pose, frames[frames.size() - 2].ground, pc0.timestamp}, m.model.info())) p.warnings.push_back(*w);
  model::SceneFlow flow = model::compose_flow(pc0.points, in, out);
  p.flow = std::move(flow.flow);
  p.is_dynamic = std::move(flow.is_dynamic);
  if (m.options.check && m.vulkan) m.check(in, out, pc0.points, p);
  if (m.options.ground == GroundMode::Auto) p.ground = std::move(masks[masks.size() - 2]);
  if (m.options.profile) p.stages = stages_since(m.profile, dispatches, host);
  return p;
}

const ModelInfo& Engine::model_info() const { return impl_->model.info(); }
const EngineOptions& Engine::options() const { return impl_->options; }

std::string Engine::device_name() const {
  if (impl_->ctx) return impl_->ctx->info().name;
  return impl_->options.backend == Backend::Cpu ? cpu_executor_name() : "pose flow (no network)";
}

std::string Engine::profile_table(size_t top_layers) const { return impl_->profile.table(top_layers); }
void Engine::write_trace(const std::string& path) const {
  // Without profiling no dispatch was timed: an empty trace would look like a run that did nothing.
  if (!impl_->options.profile) throw Error("write_trace: the engine was made without EngineOptions::profile, so nothing was timed");
  impl_->profile.write_trace(path);
}
void Engine::add_io_time(const std::string& what, double ms) {
  if (impl_->options.profile) impl_->profile.add_host(model::kStageTransfer, what, ms);
}
uint64_t Engine::validation_errors() const {
  return impl_->ctx && impl_->ctx->validation_enabled() ? impl_->ctx->validation_errors() : 0;
}

}  // namespace flow4d
