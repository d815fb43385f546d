// The OpenSceneFlow .h5 reader and flow-file writer as a FrameSource and a FlowSink.
#include "flow4d/opensceneflow.h"

#include "formats/h5log.h"
#include "formats/log_results.h"
#include "io/output_path.h"
#include "synth/lidar_scene.h"
#include "core/hidden.h"

namespace flow4d {

struct FLOW4D_HIDDEN OpenSceneFlowLog::Impl {
  io::LogReader reader;
};

OpenSceneFlowLog::OpenSceneFlowLog(const std::string& path) : impl_(new Impl{io::LogReader(path)}) {}
OpenSceneFlowLog::~OpenSceneFlowLog() = default;
size_t OpenSceneFlowLog::size() const { return impl_->reader.frames().size(); }
std::string OpenSceneFlowLog::timestamp(size_t index) const { return impl_->reader.frames().at(index); }
std::string OpenSceneFlowLog::name() const { return impl_->reader.path(); }

Frame OpenSceneFlowLog::read(size_t index) {
  io::FrameData d = impl_->reader.read(index);
  return {std::move(d.timestamp), std::move(d.lidar), d.pose, std::move(d.ground_mask)};
}

GroundTruth OpenSceneFlowLog::read_truth(size_t index) const {
  io::FrameData d = impl_->reader.read(index, true);
  return {std::move(d.flow), std::move(d.flow_is_valid), std::move(d.flow_category_indices), std::move(d.eval_mask),
          std::move(d.instance)};
}

struct FLOW4D_HIDDEN FlowFileSink::Impl {
  io::FlowWriter writer;
};

FlowFileSink::FlowFileSink(const std::string& path, bool force, const std::string& protect)
    : impl_(new Impl{io::FlowWriter(path, force, protect)}) {}
FlowFileSink::~FlowFileSink() = default;
void FlowFileSink::write(const Prediction& p) { impl_->writer.write(p.timestamp, p.flow, p.is_dynamic); }
void FlowFileSink::commit() { impl_->writer.commit(); }

struct FLOW4D_HIDDEN LogResultSink::Impl {
  io::LogResultWriter writer;
};

LogResultSink::LogResultSink(const std::string& log, const std::string& path, const std::string& name, bool in_place,
                             bool force)
    : impl_(new Impl{io::LogResultWriter(log, path, name, in_place, force)}) {}
LogResultSink::~LogResultSink() = default;
void LogResultSink::write(const Prediction& p) { impl_->writer.write(p.timestamp, p.flow); }
void LogResultSink::commit() { impl_->writer.commit(); }

FlowFrame read_flow_frame(const std::string& path, const std::string& timestamp, const std::string& result) {
  io::FlowFrame f = io::read_flow(path, timestamp, result);
  return {std::move(f.flow), std::move(f.is_dynamic)};
}

LogWriteSummary write_opensceneflow_log(FrameSource& source, const std::string& out, const LogWriteOptions& o) {
  io::check_output_path(out, o.force, std::span<const std::string>(o.protect));
  std::vector<io::FrameData> frames;
  LogWriteSummary summary;
  for (size_t i = 0; i < source.size(); ++i) {
    Frame f = source.read(i);
    io::FrameData d;
    d.timestamp = f.timestamp;
    d.pose = f.pose;
    d.ground_mask = o.ground == GroundMode::Auto   ? segment_ground(f.points, o.ground_params)
                    : o.ground == GroundMode::None ? std::vector<uint8_t>()
                                                   : f.ground;
    d.ground_mask.resize(f.size(), 0);  // no ground, or an input without a mask: no ground points
    d.lidar = std::move(f.points);
    for (uint8_t g : d.ground_mask) summary.ground_points += g != 0;
    summary.points += d.points();
    frames.push_back(std::move(d));
  }
  synth::write_log(out, frames, o.force);  // whole or not at all
  summary.frames = frames.size();
  return summary;
}

}  // namespace flow4d
