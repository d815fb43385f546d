#pragma once
// Scene flow over a whole log: a FrameSource yields frames in time order, a FlowSink takes the predictions.
// predict_log() chooses each target's window (history clamped to the first frame at the start of a log)
// and reads each frame once, however many windows it is part of.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "flow4d/engine.h"
#include "flow4d/frame.h"
#include "flow4d/export.h"

namespace flow4d {

class FLOW4D_API FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual size_t size() const = 0;  // frames, in time order
  virtual std::string timestamp(size_t index) const = 0;
  virtual Frame read(size_t index) = 0;  // throws flow4d::Error on unreadable data
  virtual std::string name() const = 0;  // for messages: a path, "memory", ...
  // Every file it reads (a log; a directory, its sweeps, trajectory and calibration): outputs are
  // checked against them, so that no command writes over its own input (flow4d/output.h).
  virtual std::vector<std::string> files() const { return {}; }
};

class FLOW4D_API FlowSink {
 public:
  virtual ~FlowSink() = default;
  virtual void write(const Prediction& prediction) = 0;
  // Called once after the last write: make the output durable and visible. A sink destroyed without
  // commit() leaves no partial output behind.
  virtual void commit() = 0;
};

// Frames held in memory.
class FLOW4D_API MemorySource final : public FrameSource {
 public:
  explicit MemorySource(std::vector<Frame> frames, std::string name = "memory");
  size_t size() const override { return frames_.size(); }
  std::string timestamp(size_t index) const override;
  Frame read(size_t index) override;
  std::string name() const override { return name_; }

 private:
  std::vector<Frame> frames_;
  std::string name_;
};

// Keeps every prediction.
class FLOW4D_API MemorySink final : public FlowSink {
 public:
  void write(const Prediction& prediction) override { predictions.push_back(prediction); }
  void commit() override { committed = true; }
  std::vector<Prediction> predictions;
  bool committed = false;
};

struct FLOW4D_API LogOptions {
  size_t first = 0;        // target frames first .. last - 1 (each needs a next frame)
  size_t last = SIZE_MAX;  // clamped to size() - 1
};

struct FLOW4D_API LogSummary {
  size_t frames = 0;            // predictions written
  double worst_check_diff = 0;  // over every frame, with EngineOptions::check
  bool check_passed = true;
  double seconds = 0;
};

// Told after each prediction: how many are done of how many, and the prediction.
using ProgressFn = std::function<void(size_t done, size_t total, const Prediction& prediction)>;

// Throws flow4d::Error when the source has fewer than 2 frames or the range selects no target; the sink
// is committed only when every target succeeded.
FLOW4D_API LogSummary predict_log(Engine& engine, FrameSource& source, FlowSink& sink, const LogOptions& options = {},
                                  const ProgressFn& progress = {});

}  // namespace flow4d
