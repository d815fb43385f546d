#include "train/time_reversal.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>
#include <string>

#include "flow4d/error.h"

namespace flow4d::train {

namespace {

// A rigid map fitted to point pairs must reproduce every pair this closely (metres); the generator's
// bodies are exactly rigid, so only float rounding is left (about 1e-5 m at 50 m).
constexpr double kRigidTolerance = 2e-3;

Eigen::Matrix4d pose_of(const io::FrameData& f) {
  Eigen::Matrix4d p;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) p(r, c) = double(f.pose[r * 4 + c]);
  return p;
}

Eigen::Vector3d point(const std::vector<float>& xyz, size_t i) {
  return {double(xyz[3 * i]), double(xyz[3 * i + 1]), double(xyz[3 * i + 2])};
}

// The rigid map M with M * from_i ~= to_i (Kabsch), or nothing when the pairs do not fix one: fewer than
// three, collinear, or not one rigid motion within kRigidTolerance.
bool fit_rigid(const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to, Eigen::Matrix4d& m) {
  if (from.size() < 3) return false;
  Eigen::Vector3d cf = Eigen::Vector3d::Zero(), ct = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < from.size(); ++i) cf += from[i], ct += to[i];
  cf /= double(from.size());
  ct /= double(to.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < from.size(); ++i) cov += (to[i] - ct) * (from[i] - cf).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d s = svd.singularValues();
  if (!(s[1] > 1e-4 * s[0]) || s[1] < 1e-6) return false;  // collinear: a rotation about the line is free
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  const Eigen::Matrix3d r = svd.matrixU() * d * svd.matrixV().transpose();
  m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = r;
  m.topRightCorner<3, 1>() = ct - r * cf;
  for (size_t i = 0; i < from.size(); ++i)
    if ((r * from[i] + m.topRightCorner<3, 1>() - to[i]).norm() > kRigidTolerance) return false;
  return true;
}

// Per instance of frame k - 1 (id > 0): the rigid map from frame k - 1's ego coordinates to where the body
// is at frame k's time, in frame k's ego coordinates (what its points' forward flow says).
std::map<int32_t, Eigen::Matrix4d> instance_motions(const io::FrameData& before) {
  std::map<int32_t, std::pair<std::vector<Eigen::Vector3d>, std::vector<Eigen::Vector3d>>> pairs;
  for (size_t i = 0; i < before.points(); ++i) {
    if (before.instance[i] == 0 || (!before.flow_is_valid.empty() && !before.flow_is_valid[i])) continue;
    const Eigen::Vector3d p = point(before.lidar, i), f = point(before.flow, i);
    if (!p.allFinite() || !f.allFinite()) continue;
    auto& [from, to] = pairs[before.instance[i]];
    from.push_back(p);
    to.push_back(p + f);
  }
  std::map<int32_t, Eigen::Matrix4d> motions;
  for (const auto& [id, fromto] : pairs) {
    Eigen::Matrix4d m;
    if (fit_rigid(fromto.first, fromto.second, m)) motions[id] = m;
  }
  return motions;
}

}  // namespace

std::vector<size_t> reversed_window_indices(size_t k, uint32_t num_frames, size_t total) {
  if (k == 0 || k >= total) throw Error("time reversal: frame " + std::to_string(k) + " has no previous frame to flow back to");
  std::vector<size_t> w;
  for (int64_t i = int64_t(k) + int64_t(num_frames) - 2; i >= int64_t(k) - 1; --i) w.push_back(std::min<size_t>(size_t(i), total - 1));
  return w;
}

bool can_reverse(const LogFrames& log, size_t target) {
  if (target + 1 >= log.frames.size()) return false;
  const io::FrameData &a = log.frames[target], &b = log.frames[target + 1];
  return a.points() > 0 && a.instance.size() == a.points() && b.instance.size() == b.points() &&
         a.flow.size() == a.lidar.size();
}

io::FrameData backward_truth(const LogFrames& log, size_t k) {
  if (k == 0 || k >= log.frames.size())
    throw Error("time reversal: frame " + std::to_string(k) + " of '" + log.name + "' has no previous frame to flow back to");
  const io::FrameData& before = log.frames[k - 1];
  io::FrameData now = log.frames[k];
  for (const io::FrameData* f : {&before, static_cast<const io::FrameData*>(&now)})
    if (f->instance.size() != f->points())
      throw Error("time reversal needs per-point instance ids (flow_instance_id), which '" + log.name + "' frame " +
                  f->timestamp + " does not have");
  if (before.flow.size() != before.lidar.size())
    throw Error("time reversal: '" + log.name + "' frame " + before.timestamp + " has no ground-truth flow");
  const std::map<int32_t, Eigen::Matrix4d> motions = instance_motions(before);
  // The ego's own motion from frame k - 1 to frame k in the same terms: what a static point's flow is.
  const Eigen::Matrix4d static_back = pose_of(before).inverse() * pose_of(now);
  now.flow.assign(now.lidar.size(), 0.f);
  now.flow_is_valid.assign(now.points(), 1);
  for (size_t i = 0; i < now.points(); ++i) {
    const Eigen::Vector3d x = point(now.lidar, i);
    Eigen::Matrix4d back = static_back;
    if (now.instance[i] != 0) {
      const auto m = motions.find(now.instance[i]);
      if (m == motions.end()) {
        now.flow_is_valid[i] = 0;
        continue;
      }
      back = m->second.inverse();
    }
    const Eigen::Vector3d moved = back.topLeftCorner<3, 3>() * x + back.topRightCorner<3, 1>();
    for (int c = 0; c < 3; ++c) now.flow[3 * i + c] = float(moved[c] - x[c]);
  }
  return now;
}

std::vector<io::FrameData> reversed_log(const LogFrames& log) {
  const size_t n = log.frames.size();
  std::vector<io::FrameData> out;
  size_t labelled = 0;
  for (size_t r = 0; r < n; ++r) {
    const size_t k = n - 1 - r;
    io::FrameData f = k >= 1 && can_reverse(log, k - 1) ? backward_truth(log, k) : log.frames[k];
    if (!(k >= 1 && can_reverse(log, k - 1))) {
      f.flow.clear();
      f.flow_is_valid.clear();
      f.flow_category_indices.clear();
      f.instance.clear();
    } else {
      ++labelled;
    }
    f.timestamp = log.frames[r].timestamp;
    out.push_back(std::move(f));
  }
  if (labelled == 0 && n > 1)
    throw Error("time reversal needs per-point instance ids (flow_instance_id) in consecutive frames; '" + log.name +
                "' has none");
  return out;
}

}  // namespace flow4d::train
