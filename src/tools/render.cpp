// flow4d::render_frame: one frame's bird's-eye picture (src/eval/render.h) from a log and a prediction.
#include "flow4d/render.h"

#include <algorithm>

#include "eval/evaluate_log.h"
#include "eval/render.h"
#include "flow4d/error.h"
#include "formats/h5log.h"
#include "formats/png.h"
#include "io/output_path.h"

namespace flow4d {

namespace {

// `frame`: a timestamp of the log, or an index into it; empty: the first.
size_t frame_index(const io::LogReader& reader, const std::string& frame, const std::string& log) {
  if (frame.empty()) return 0;
  const auto& fs = reader.frames();
  if (auto it = std::find(fs.begin(), fs.end(), frame); it != fs.end()) return size_t(it - fs.begin());
  if (frame.size() <= 15 && frame.find_first_not_of("0123456789") == std::string::npos &&
      std::stoull(frame) < fs.size())
    return std::stoull(frame);
  throw Error("frame '" + frame + "' is neither a timestamp nor an index of " + log);
}

}  // namespace

RenderSummary render_frame(const std::string& log, const std::string& png, const RenderOptions& o) {
  const io::Inputs inputs{log, o.prediction};
  io::check_output_path(png, o.force, inputs);
  if (!o.ply.empty()) io::check_output_path(o.ply, o.force, inputs);
  io::check_distinct_outputs({png, o.ply});
  const io::LogReader reader(log);
  const size_t index = frame_index(reader, o.frame, log);
  if (index + 1 >= reader.frames().size())
    throw Error("frame " + std::to_string(index) + " has no next frame, so no flow");
  const io::FrameData f = reader.read(index, true), next = reader.read(index + 1);
  const std::vector<float> pf = eval::pose_flow(f, next);
  std::vector<float> flow = f.flow;
  if (!o.prediction.empty()) flow = io::read_flow(o.prediction, f.timestamp, o.result).flow;
  if (flow.empty()) throw Error("frame " + f.timestamp + " has no ground truth; pass --pred");
  if (flow.size() != f.lidar.size()) throw Error("the prediction does not match the frame's points");
  std::vector<uint8_t> mask(f.points(), 1);
  for (size_t i = 0; i < f.ground_mask.size(); ++i) mask[i] = !f.ground_mask[i];
  const bool both = !o.prediction.empty() && !f.flow.empty();
  eval::BevOptions bev;
  bev.range = o.range;
  bev.pixels = o.pixels;
  bev.max_flow = o.max_flow;
  const io::Image img =
      eval::render_bev(f.lidar, flow, both ? std::span<const float>(f.flow) : std::span<const float>(), pf, mask, bev);
  io::write_png(png, img, io::existing_for(o.force));
  if (!o.ply.empty()) eval::write_ply(o.ply, f.lidar, flow, pf, o.max_flow, io::existing_for(o.force));
  return {f.timestamp, f.points(), img.width, img.height, both};
}

}  // namespace flow4d
