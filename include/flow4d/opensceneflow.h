#pragma once
// OpenSceneFlow / DeFlow .h5 logs (one group per frame, named by its timestamp in nanoseconds, holding
// `lidar`, `pose`, `ground_mask` and, where present, ground truth), and flow4d's flow files, which use
// the same grouping. Part of flow4d::tools (links HDF5), not of the engine itself.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "flow4d/engine.h"
#include "flow4d/ground.h"
#include "flow4d/log.h"
#include "flow4d/export.h"

namespace flow4d {

// Ground truth and evaluation fields of one frame; empty vectors where the log has none.
struct FLOW4D_API GroundTruth {
  std::vector<float> flow;                     // N x 3
  std::vector<uint8_t> flow_is_valid;          // N
  std::vector<uint8_t> flow_category_indices;  // N: 0 background, 1..30 AV2 classes
  std::vector<uint8_t> eval_mask;              // N
  std::vector<int32_t> instance;               // N: 0 background, else one id per object
};

class FLOW4D_API OpenSceneFlowLog final : public FrameSource {
 public:
  // Throws flow4d::Error when the file is missing or is not an OpenSceneFlow log.
  explicit OpenSceneFlowLog(const std::string& path);
  ~OpenSceneFlowLog() override;
  size_t size() const override;
  std::string timestamp(size_t index) const override;  // sorted numerically
  Frame read(size_t index) override;
  std::string name() const override;
  std::vector<std::string> files() const override { return {name()}; }
  GroundTruth read_truth(size_t index) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A flow file: one group per predicted frame with `flow` float32 [N,3] and `is_dynamic` bool [N]. Written
// to PATH.partial and moved to PATH by commit(), so a run that fails leaves no half-written output. An
// existing PATH is replaced only with `force`; `inputs` (the files the run reads: FrameSource::files(),
// the weights) are never written, even with it.
class FLOW4D_API FlowFileSink final : public FlowSink {
 public:
  FlowFileSink(const std::string& path, bool force = false, const std::vector<std::string>& inputs = {});
  ~FlowFileSink() override;
  void write(const Prediction& prediction) override;
  void commit() override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// OpenSceneFlow's in-log results: each prediction's flow (float32 [N,3], ego motion included) as dataset
// `name` inside its frame's group of a copy of `log` written to `path` at commit(), or of `log` itself
// with `in_place` (replaced atomically then, never half-written). `path` is replaced only with `force`;
// a frame's existing result `name` too. `name` may not be one of the log's own datasets. `path` is never
// `log` (unless in_place) nor one of `inputs`. In place, a symlinked log has the file it names replaced,
// its permission bits are kept, and a log with several hard links is refused (replacing one name would
// split them).
class FLOW4D_API LogResultSink final : public FlowSink {
 public:
  LogResultSink(const std::string& log, const std::string& path, const std::string& name, bool in_place = false,
                bool force = false, const std::vector<std::string>& inputs = {});
  ~LogResultSink() override;
  void write(const Prediction& prediction) override;
  void commit() override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// One frame of a flow file, read back.
struct FLOW4D_API FlowFrame {
  std::vector<float> flow;
  std::vector<uint8_t> is_dynamic;
};
// With `result`, `path` is a log holding in-log results and the flow is dataset `result` of the frame
// (is_dynamic is then empty: OpenSceneFlow stores none).
FLOW4D_API FlowFrame read_flow_frame(const std::string& path, const std::string& timestamp,
                                     const std::string& result = {});

// Any frame source (a directory of sweeps, another log) written as an OpenSceneFlow log, whole or not at
// all (`flow4d convert`): points, poses and a ground mask per frame.
struct FLOW4D_API LogWriteOptions {
  GroundMode ground = GroundMode::Given;  // the frames' own masks; Auto: segmented (ground_params); None: no ground
  GroundParams ground_params;
  bool force = false;                // replace an existing file
  std::vector<std::string> protect;  // inputs besides the source's files(), never written over, force or not
};
struct FLOW4D_API LogWriteSummary {
  size_t frames = 0, points = 0, ground_points = 0;
  // How the frames' groups were named (readers take digits only): "as given", "nanoseconds from the
  // names' seconds" (sweeps named 1634567890.100000.bin), or "frame indices (...)" (scan_000000.bin).
  std::string frame_names;
};
FLOW4D_API LogWriteSummary write_opensceneflow_log(FrameSource& source, const std::string& out,
                                                   const LogWriteOptions& options = {});

}  // namespace flow4d
