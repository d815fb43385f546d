// flow4d::Engine: one model on one executor, predicting a window at a time.
#include "flow4d/engine.h"

#include <cmath>
#include <cstdio>
#include <mutex>

#include "api/model_data.h"
#include "api/runtime_environment.h"
#include "backend/backend.h"
#include "flow4d/error.h"
#include "io/output_path.h"
#include "model/layer_check.h"
#include "model/profile.h"
#include "core/hidden.h"

namespace flow4d {

const char* to_string(Backend b) {
  switch (b) {
    case Backend::Vulkan:
      return "vulkan";
    case Backend::Cpu:
      return "cpu";
    case Backend::PoseFlow:
      return "pose";
  }
  return "?";
}

Backend backend_from_string(const std::string& name) {
  for (Backend b : {Backend::Vulkan, Backend::Cpu, Backend::PoseFlow})
    if (name == to_string(b)) return b;
  throw Error("unknown backend '" + name + "' (vulkan, cpu or pose)");
}

std::vector<std::string> backend_names() { return backend::backend_names(); }

const char* to_string(Precision p) { return p == Precision::FP16 ? "fp16" : "fp32"; }

Precision precision_from_string(const std::string& name) {
  for (Precision p : {Precision::FP32, Precision::FP16})
    if (name == to_string(p)) return p;
  throw Error("unknown precision '" + name + "' (fp32 or fp16)");
}

namespace {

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

std::string frame_name(std::span<const FrameView> window, size_t f) {
  return "frame " + std::to_string(f) + (window[f].timestamp.empty() ? "" : " (" + window[f].timestamp + ")");
}

// GroundMode::Given takes a window without masks as having no ground points. A window where some frames
// have one and others not holds a frame that lost its mask (an .h5 frame without ground_mask): its ground
// would enter the network and move the flow by metres, so it is refused.
void check_given_masks(std::span<const FrameView> window) {
  size_t with = window.size(), without = window.size();
  for (size_t f = 0; f < window.size(); ++f)
    if (window[f].size() > 0) (window[f].ground.empty() ? without : with) = f;
  if (with < window.size() && without < window.size())
    throw Error(frame_name(window, without) + " has no ground mask but " + frame_name(window, with) +
                " has one: give every frame its mask, or pass ground 'auto' to segment them (GroundMode::Auto; "
                "--ground auto; Python: ground='auto'), or 'none'");
}

std::vector<model::LogFrame> model_frames(std::span<const FrameView> window, const EngineOptions& o, uint32_t frames) {
  if (window.size() != frames)
    throw Error("the model takes windows of " + std::to_string(frames) + " frames, got " +
                std::to_string(window.size()));
  std::vector<model::LogFrame> out;
  for (size_t f = 0; f < window.size(); ++f) {
    const FrameView& v = window[f];
    const std::string which = frame_name(window, f);
    if (v.points.size() % 3)
      throw Error(which + ": points must be N x 3 floats, got " + std::to_string(v.points.size()) + " values");
    if (v.size() > o.max_points)
      throw Error(which + " has " + std::to_string(v.size()) +
                  " points, more than max_points = " + std::to_string(o.max_points) + " (flow4d infer --max-points)");
    out.push_back({v.points, v.ground, v.pose});
  }
  if (o.ground == GroundMode::Given) check_given_masks(window);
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
    for (int a = 0; a < 3; ++a)
      in = in && pc0.points[3 * i + a] >= m.range_min[a] && pc0.points[3 * i + a] < m.range_max[a];
    inside += in;
  }
  if (considered == 0 || 2 * inside >= considered) return std::nullopt;
  char text[400];
  std::snprintf(
      text, sizeof text,
      "only %.1f%% of frame %s's non-ground points lie inside the model's range (z %.1f .. %.1f m): are the points "
      "in the frame the weights expect (sensor or vehicle; see --extrinsic / --z-offset)?",
      100.0 * double(inside) / double(considered), pc0.timestamp.c_str(), m.range_min[2], m.range_max[2]);
  return std::string(text);
}

}  // namespace

struct FLOW4D_HIDDEN Engine::Impl {
  Model model;
  EngineOptions options;
  std::unique_ptr<backend::Backend> backend;
  model::Profile profile;
  // Taken by every public call that reaches the backend or the profile: the executors and the profile
  // keep state across runs (two threads' predicts crashed lavapipe), so calls on one Engine take turns.
  // It cannot move, so Impl is built in place.
  std::mutex mutex;

  const model::ModelGraph& graph() const { return model.data().graph; }
  model::Profile* profiling() { return options.profile ? &profile : nullptr; }
  // GroundMode::Auto: every frame's mask, on the backend's processor, timed as the "ground" stage.
  std::vector<std::vector<uint8_t>> segment_ground(std::span<const FrameView> window) {
    std::vector<std::vector<uint8_t>> masks;
    for (const FrameView& f : window)
      masks.push_back(backend->segment_ground(f.points, options.ground_params, profiling()));
    return masks;
  }
};

namespace {

// EngineOptions::check: the CPU executor's run of the same window, compared layer by layer and in the flow.
CheckReport check_against_cpu(const model::ModelGraph& graph, double tolerance, const model::ModelInput& in,
                              const model::ModelOutput& out, std::span<const float> pc0,
                              const std::vector<float>& flow) {
  const model::ModelOutput ref_out = backend::reference_run(graph, in);
  const model::SceneFlow ref_flow = model::compose_flow(pc0, in, ref_out);
  CheckReport report;
  report.flow_max_abs = model::max_abs_diff(flow, ref_flow.flow);
  report.passed = report.flow_max_abs <= tolerance;
  for (const auto& l : model::compare_layers(graph, out, ref_out))
    report.layers.push_back({l.name, l.values, l.max_abs, l.max_rel});
  return report;
}

}  // namespace

Engine::Engine(const Model& model, const EngineOptions& options) : impl_(new Impl{model, options, {}, {}, {}}) {
  if (options.check_tolerance < 0 || std::isnan(options.check_tolerance))
    throw Error("the check tolerance must be >= 0");
  check_ground_params(options.ground_params);
  const backend::BackendOptions bo{.device = options.device,
                                   .validation = options.validation,
                                   .fp16 = options.precision == Precision::FP16,
                                   .tuned = options.tuned,
                                   .runtime = api::runtime_options_from_environment()};
  impl_->backend = backend::make_backend(to_string(options.backend), impl_->graph(), bo);
  impl_->profile.tuning = impl_->backend->tuning();
  impl_->profile.device = impl_->backend->device_name();
}

Engine::~Engine() = default;
Engine::Engine(Engine&&) noexcept = default;
Engine& Engine::operator=(Engine&&) noexcept = default;

Prediction Engine::predict(std::span<const FrameView> window) {
  Impl& m = *impl_;
  const std::lock_guard<std::mutex> lock(m.mutex);
  std::vector<model::LogFrame> frames = model_frames(window, m.options, m.graph().config.num_frames());
  const FrameView& pc0 = window[window.size() - 2];
  Prediction p;
  p.timestamp = pc0.timestamp;
  size_t not_finite = 0;
  for (size_t i = 0; i < pc0.size(); ++i)
    not_finite += !(std::isfinite(pc0.points[3 * i]) && std::isfinite(pc0.points[3 * i + 1]) &&
                    std::isfinite(pc0.points[3 * i + 2]));
  if (not_finite)
    p.warnings.push_back("frame " + pc0.timestamp + " has " + std::to_string(not_finite) +
                         " point(s) with non-finite coordinates: they stay out of the network and get NaN flow");

  const size_t dispatches = m.profile.dispatches.size(), host = m.profile.host.size();
  std::vector<std::vector<uint8_t>> masks;
  if (m.options.ground == GroundMode::Auto) masks = m.segment_ground(window);
  for (size_t f = 0; f < frames.size(); ++f)
    frames[f].ground = m.options.ground == GroundMode::Auto   ? std::span<const uint8_t>(masks[f])
                       : m.options.ground == GroundMode::None ? std::span<const uint8_t>()
                                                              : frames[f].ground;
  const model::ModelInput in = model::prepare_input(frames, m.graph().config);
  const model::ModelOutput out = m.backend->run(in, m.options.check && m.backend->checked_against_cpu(), m.profiling());
  p.sites = out.sites;
  if (m.backend->runs_network() && out.sites == 0)
    p.warnings.push_back("no point of frame " + pc0.timestamp +
                         "'s window is inside the model's range; flow is ego motion only");
  else if (m.backend->runs_network())
    if (auto w = range_warning({pc0.points, pc0.pose, frames[frames.size() - 2].ground, pc0.timestamp}, m.model.info()))
      p.warnings.push_back(*w);
  model::SceneFlow flow = model::compose_flow(pc0.points, in, out);
  p.flow = std::move(flow.flow);
  p.is_dynamic = std::move(flow.is_dynamic);
  if (m.options.check && m.backend->checked_against_cpu())
    p.check = check_against_cpu(m.graph(), m.options.check_tolerance, in, out, pc0.points, p.flow);
  if (m.options.ground == GroundMode::Auto) p.ground = std::move(masks[masks.size() - 2]);
  if (m.options.profile) p.stages = stages_since(m.profile, dispatches, host);
  return p;
}

const ModelInfo& Engine::model_info() const { return impl_->model.info(); }
const EngineOptions& Engine::options() const { return impl_->options; }

std::string Engine::device_name() const {
  const std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->backend->device_name();
}

std::string Engine::profile_table(size_t top_layers) const {
  const std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->profile.table(top_layers);
}
void Engine::write_trace(const std::string& path, bool force) const {
  const std::lock_guard<std::mutex> lock(impl_->mutex);
  // Without profiling no dispatch was timed: an empty trace would look like a run that did nothing.
  if (!impl_->options.profile)
    throw Error("write_trace: the engine was made without EngineOptions::profile, so nothing was timed");
  io::check_output_path(path, force);
  impl_->profile.write_trace(path, io::existing_for(force));
}
void Engine::add_io_time(const std::string& what, double ms) {
  const std::lock_guard<std::mutex> lock(impl_->mutex);
  if (impl_->options.profile) impl_->profile.add_host(model::kStageTransfer, what, ms);
}
uint64_t Engine::validation_errors() const {
  const std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->backend->validation_errors();
}

}  // namespace flow4d
