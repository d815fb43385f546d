// flow4d::transform_log: the training augmentation (src/train/sample.h, time_reversal.h) on a whole log.
#include "flow4d/transform.h"

#include <cmath>
#include <numbers>

#include "flow4d/error.h"
#include "formats/h5log.h"
#include "io/output_path.h"
#include "synth/lidar_scene.h"
#include "train/sample.h"
#include "train/time_reversal.h"

namespace flow4d {

size_t transform_log(const std::string& input, const std::string& out, const TransformOptions& o) {
  if (!std::isfinite(o.yaw_degrees) || std::abs(o.yaw_degrees) > 360)
    throw Error("transform: --yaw must be a finite number of degrees in -360 .. 360");
  if (o.yaw_degrees == 0 && !o.mirror && !o.reverse)
    throw Error("transform: nothing to do; give --yaw DEGREES, --mirror and/or --reverse");
  io::check_output_path(out, o.force, {input});
  const train::Augmentation a{o.yaw_degrees * std::numbers::pi / 180.0, o.mirror};
  const io::LogReader log(input);
  train::LogFrames read{input, {}};
  for (size_t i = 0; i < log.frames().size(); ++i) read.frames.push_back(log.read(i, true));
  std::vector<io::FrameData> frames = o.reverse ? train::reversed_log(read) : std::move(read.frames);
  for (io::FrameData& f : frames) f = train::augment_frame(f, a);
  synth::write_log(out, frames, o.force);
  return frames.size();
}

}  // namespace flow4d
