// The OpenSceneFlow .h5 reader and flow-file writer as a FrameSource and a FlowSink.
#include "flow4d/opensceneflow.h"

#include <algorithm>

#include "flow4d/interrupt.h"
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

FlowFileSink::FlowFileSink(const std::string& path, bool force, const std::vector<std::string>& inputs)
    : impl_(new Impl{io::FlowWriter(path, force, inputs)}) {}
FlowFileSink::~FlowFileSink() = default;
void FlowFileSink::write(const Prediction& p) { impl_->writer.write(p.timestamp, p.flow, p.is_dynamic); }
void FlowFileSink::commit() { impl_->writer.commit(); }

struct FLOW4D_HIDDEN LogResultSink::Impl {
  io::LogResultWriter writer;
};

LogResultSink::LogResultSink(const std::string& log, const std::string& path, const std::string& name, bool in_place,
                             bool force, const std::vector<std::string>& inputs)
    : impl_(new Impl{io::LogResultWriter(log, path, name, in_place, force, inputs)}) {}
LogResultSink::~LogResultSink() = default;
void LogResultSink::write(const Prediction& p) { impl_->writer.write(p.timestamp, p.flow); }
void LogResultSink::commit() { impl_->writer.commit(); }

FlowFrame read_flow_frame(const std::string& path, const std::string& timestamp, const std::string& result) {
  io::FlowFrame f = io::read_flow(path, timestamp, result);
  return {std::move(f.flow), std::move(f.is_dynamic)};
}

namespace {

bool all_digits(const std::string& s) { return !s.empty() && s.find_first_not_of("0123456789") == std::string::npos; }

// "1634567890.5" seconds as "1634567890500000000" nanoseconds, by the digits (a double would round them);
// "" when `s` is not a non-negative decimal number of seconds.
std::string seconds_as_nanoseconds(const std::string& s) {
  const size_t dot = s.find('.');
  const std::string whole = s.substr(0, dot), fraction = dot == std::string::npos ? "" : s.substr(dot + 1);
  if (!all_digits(whole) || (!fraction.empty() && !all_digits(fraction)) || whole.size() > 10) return {};
  std::string ns = whole + (fraction + "000000000").substr(0, 9);
  ns.erase(0, std::min(ns.find_first_not_of('0'), ns.size() - 1));
  return ns;
}

bool increasing(const std::vector<std::string>& names) {  // as numbers, names of digits without leading zeros
  for (size_t i = 1; i < names.size(); ++i)
    if (names[i].size() < names[i - 1].size() || (names[i].size() == names[i - 1].size() && names[i] <= names[i - 1]))
      return false;
  return true;
}

// Group names every reader of logs reads back (digits, increasing in the source's order): the frames' own
// names when they are such numbers, nanoseconds when they are seconds, else the frames' indices.
std::vector<std::string> group_names(const FrameSource& source, std::string* how) {
  std::vector<std::string> given, ns;
  for (size_t i = 0; i < source.size(); ++i) {
    given.push_back(source.timestamp(i));
    ns.push_back(seconds_as_nanoseconds(given.back()));
  }
  *how = "as given";
  if (std::all_of(given.begin(), given.end(), all_digits)) return given;
  *how = "nanoseconds from the names' seconds";
  if (std::none_of(ns.begin(), ns.end(), [](const std::string& n) { return n.empty(); }) && increasing(ns)) return ns;
  *how = "frame indices (the frame names are not increasing times)";
  const size_t width = std::max<size_t>(6, std::to_string(given.size()).size());
  for (size_t i = 0; i < given.size(); ++i) {
    const std::string n = std::to_string(i);
    given[i] = std::string(width - n.size(), '0') + n;
  }
  return given;
}

}  // namespace

LogWriteSummary write_opensceneflow_log(FrameSource& source, const std::string& out, const LogWriteOptions& o) {
  io::Inputs inputs(o.protect);
  inputs.add(source.files());
  io::check_output_path(out, o.force, inputs);
  if (o.ground == GroundMode::Auto) check_ground_params(o.ground_params);  // before the first frame
  std::vector<io::FrameData> frames;
  LogWriteSummary summary;
  const std::vector<std::string> names = group_names(source, &summary.frame_names);
  for (size_t i = 0; i < source.size(); ++i) {
    throw_if_stop_requested();
    Frame f = source.read(i);
    io::FrameData d;
    d.timestamp = names[i];
    d.pose = f.pose;
    d.ground_mask = o.ground == GroundMode::Auto   ? segment_ground(f.points, o.ground_params)
                    : o.ground == GroundMode::None ? std::vector<uint8_t>()
                                                   : f.ground;
    if (o.ground == GroundMode::Given && f.size() > 0 && f.ground.empty())  // would be written as "no ground"
      throw Error("'" + source.name() + "' frame " + f.timestamp +
                  " has no ground mask, and --ground file (the default) copies the input's own: pass --ground auto "
                  "to segment it, or --ground none");
    d.ground_mask.resize(f.size(), 0);  // --ground none: no ground points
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
