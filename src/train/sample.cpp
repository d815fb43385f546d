#include "train/sample.h"

#include <Eigen/Dense>
#include <cmath>
#include <numbers>

#include "flow4d/error.h"
#include "host_ref/voxelize.h"
#include "train/time_reversal.h"

namespace flow4d::train {

LogFrames load_log(const std::string& path) {
  const io::LogReader reader(path);
  LogFrames log{path, {}};
  for (size_t i = 0; i < reader.frames().size(); ++i) {
    log.frames.push_back(reader.read(i, true));
    if (log.frames.back().flow.empty() && !log.frames.back().lidar.empty() &&
        i + 1 < reader.frames().size())  // the last frame has nowhere to flow
      throw Error("training data '" + path + "' frame " + reader.frames()[i] + " has no ground-truth flow");
    // Training keeps ground points out of the network and the loss by each frame's mask, as infer's
    // default --ground file does; without one, the frame's ground would be trained on as if it moved.
    if (log.frames.back().ground_mask.empty() && !log.frames.back().lidar.empty())
      throw Error("training data '" + path + "' frame " + reader.frames()[i] +
                  " has no ground_mask: training takes every frame's ground mask (as infer --ground file "
                  "does); leave the log out, or add its frames' masks");
  }
  if (log.frames.size() < 2) throw Error("training data '" + path + "' has fewer than 2 frames");
  return log;
}

Augmentation Augmentation::draw(std::mt19937_64& rng, bool rotate) {
  std::uniform_real_distribution<double> yaw(-std::numbers::pi, std::numbers::pi);
  Augmentation a;
  a.yaw = yaw(rng);  // drawn either way, so the mirror's coin is the same draw with and without rotations
  if (!rotate) a.yaw = 0;
  a.mirror = (rng() & 1) != 0;
  return a;
}

namespace {
Eigen::Matrix3d linear_map(const Augmentation& a) {
  Eigen::Matrix3d r = Eigen::AngleAxisd(a.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  if (a.mirror) r = Eigen::Vector3d(1, -1, 1).asDiagonal() * r;
  return r;
}

void map_rows(std::vector<float>& xyz, const Eigen::Matrix3d& m) {
  for (size_t i = 0; i + 2 < xyz.size(); i += 3) {
    const Eigen::Vector3d p = m * Eigen::Vector3d(xyz[i], xyz[i + 1], xyz[i + 2]);
    for (int k = 0; k < 3; ++k) xyz[i + k] = float(p[k]);
  }
}
}  // namespace

io::FrameData augment_frame(const io::FrameData& f, const Augmentation& a) {
  if (a.yaw == 0 && !a.mirror) return f;
  const Eigen::Matrix3d m = linear_map(a);
  io::FrameData out = f;
  map_rows(out.lidar, m);
  map_rows(out.flow, m);
  // A rotation keeps the city where it is (P A^-1); a mirror cannot (a pose must stay a rotation), so it
  // mirrors the city too: P' = F P A^-1 with F the mirror or the identity, which keeps det P' = +1 and
  // turns every relative motion into A T A^-1.
  Eigen::Matrix4d pose, inverse = Eigen::Matrix4d::Identity(), mirror = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) pose(r, c) = f.pose[r * 4 + c];
  inverse.topLeftCorner<3, 3>() = m.inverse();
  if (a.mirror) mirror(1, 1) = -1;
  const Eigen::Matrix4d p = mirror * pose * inverse;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) out.pose[r * 4 + c] = float(p(r, c));
  return out;
}

TrainSample make_sample(const LogFrames& log, size_t target, const model::ModelConfig& config, const Augmentation& a) {
  if (target + 1 >= log.frames.size())
    throw Error("training sample: frame " + std::to_string(target) + " has no successor");
  const size_t total = log.frames.size();
  const std::vector<size_t> indices = a.reverse ? reversed_window_indices(target + 1, config.num_frames(), total)
                                                : model::window_indices(target, config.num_frames(), total);
  std::vector<io::FrameData> frames;
  for (size_t w = 0; w < indices.size(); ++w)
    frames.push_back(augment_frame(
        a.reverse && w + 2 == indices.size() ? backward_truth(log, target + 1) : log.frames[indices[w]], a));
  TrainSample s;
  s.input = model::prepare_input(io::model_frames(frames), config);
  const io::FrameData& pc0 = frames[frames.size() - 2];
  const size_t n = s.input.pc0_kept.size();
  s.gt_residual = core::RowMatrix::Zero(Eigen::Index(n), 3);
  s.valid.assign(n, 0);
  for (size_t j = 0; j < n; ++j) {
    const uint32_t i = s.input.pc0_kept[j];
    const float* p = &pc0.lidar[3 * size_t(i)];
    const auto moved = ref::warp_point(s.input.pc0_to_pc1, p[0], p[1], p[2]);  // the pose flow compose_flow adds
    bool finite = true;
    for (int k = 0; k < 3; ++k) {
      s.gt_residual(Eigen::Index(j), k) = pc0.flow[3 * size_t(i) + k] - (moved[k] - p[k]);
      finite = finite && std::isfinite(s.gt_residual(Eigen::Index(j), k));
    }
    s.valid[j] = finite && (pc0.flow_is_valid.empty() || pc0.flow_is_valid[i]);
  }
  return s;
}

}  // namespace flow4d::train
