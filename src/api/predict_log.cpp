// predict_log(): windows over a FrameSource, each frame read once, predictions into a FlowSink.
#include <chrono>
#include <map>

#include "flow4d/error.h"
#include "flow4d/interrupt.h"
#include "flow4d/log.h"
#include "model/window_input.h"

namespace flow4d {

MemorySource::MemorySource(std::vector<Frame> frames, std::string name)
    : frames_(std::move(frames)), name_(std::move(name)) {}

std::string MemorySource::timestamp(size_t index) const { return frames_.at(index).timestamp; }

Frame MemorySource::read(size_t index) {
  if (index >= frames_.size()) throw Error(name_ + ": no frame " + std::to_string(index));
  return frames_[index];
}

namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// GroundMode::Given (--ground file) predicts with each frame's own mask. A frame of a log without one
// would send its ground into the network and move the flow by metres, with no word: refused instead.
void check_has_mask(const FrameSource& source, const Frame& f) {
  if (f.size() == 0 || !f.ground.empty()) return;
  throw Error("'" + source.name() + "' frame " + f.timestamp +
              " has no ground mask, and --ground file (the default) predicts with the input's own: pass --ground "
              "auto to segment it, or --ground none (Python: Engine(..., ground='auto' or 'none'); C++: "
              "EngineOptions::ground)");
}

// Consecutive windows share all frames but one: each frame is read once and dropped when no later
// window needs it. With `masks_required`, every frame read must carry a ground mask.
class FrameCache {
 public:
  FrameCache(FrameSource& source, bool masks_required) : source_(source), masks_required_(masks_required) {}
  std::vector<FrameView> window(const std::vector<size_t>& indices) {
    for (auto it = frames_.begin(); it != frames_.end();)
      it = it->first < indices.front() ? frames_.erase(it) : std::next(it);
    std::vector<FrameView> views;
    for (size_t i : indices) {
      auto it = frames_.find(i);
      if (it == frames_.end()) {
        it = frames_.emplace(i, source_.read(i)).first;
        if (masks_required_) check_has_mask(source_, it->second);
      }
      views.push_back(it->second.view());
    }
    return views;
  }

 private:
  FrameSource& source_;
  bool masks_required_;
  std::map<size_t, Frame> frames_;
};

}  // namespace

LogSummary predict_log(Engine& engine, FrameSource& source, FlowSink& sink, const LogOptions& options,
                       const ProgressFn& progress) {
  const auto t_start = std::chrono::steady_clock::now();
  const size_t total = source.size();
  if (total < 2)
    throw Error("'" + source.name() + "' has " + std::to_string(total) + " frame(s); scene flow needs at least 2");
  const size_t first = options.first, last = std::min(options.last, total - 1);
  if (first >= last)
    throw Error("frames " + std::to_string(first) + ".." + std::to_string(options.last) + " of '" + source.name() +
                "' select no frame with a successor (targets 0.." + std::to_string(total - 1) + ")");
  LogSummary summary;
  FrameCache cache(source, engine.options().ground == GroundMode::Given);
  for (size_t target = first; target < last; ++target) {
    throw_if_stop_requested();  // between frames: the sink, uncommitted, leaves nothing
    auto t0 = std::chrono::steady_clock::now();
    const std::vector<FrameView> window =
        cache.window(model::window_indices(target, engine.model_info().frames, total));
    engine.add_io_time("read input", ms_since(t0));
    const Prediction p = engine.predict(window);
    if (p.check) {
      summary.worst_check_diff = std::max(summary.worst_check_diff, p.check->flow_max_abs);
      summary.check_passed &= p.check->passed;
    }
    t0 = std::chrono::steady_clock::now();
    sink.write(p);
    engine.add_io_time("write output", ms_since(t0));
    summary.frames += 1;
    if (progress) progress(target - first + 1, last - first, p);
  }
  sink.commit();
  summary.seconds = ms_since(t_start) / 1000;
  return summary;
}

}  // namespace flow4d
