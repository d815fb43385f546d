#include "train/time_reversal.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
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
  // Collinear, or nearly (a strip under a tenth as wide as it is long): the rotation about it is not fixed.
  if (!(s[1] > 1e-2 * s[0]) || s[1] < 1e-6) return false;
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

// A body's motion back from frame k to frame k - 1, and the points it showed in frame k - 1.
struct BodyMotion {
  Eigen::Matrix4d back;
  std::vector<Eigen::Vector3d> seen_before;
};

// Per instance of frame k - 1 (id > 0): the rigid map its points' forward flow describes (frame k - 1's
// ego coordinates to where the body is at frame k's time, in frame k's), inverted.
std::map<int32_t, BodyMotion> body_motions(const io::FrameData& before) {
  std::map<int32_t, std::pair<std::vector<Eigen::Vector3d>, std::vector<Eigen::Vector3d>>> pairs;
  for (size_t i = 0; i < before.points(); ++i) {
    if (before.instance[i] == 0 || (!before.flow_is_valid.empty() && !before.flow_is_valid[i])) continue;
    const Eigen::Vector3d p = point(before.lidar, i), f = point(before.flow, i);
    if (!p.allFinite() || !f.allFinite()) continue;
    auto& [from, to] = pairs[before.instance[i]];
    from.push_back(p);
    to.push_back(p + f);
  }
  std::map<int32_t, BodyMotion> motions;
  for (auto& [id, fromto] : pairs) {
    Eigen::Matrix4d m;
    if (fit_rigid(fromto.first, fromto.second, m)) motions[id] = {m.inverse(), std::move(fromto.first)};
  }
  return motions;
}

// An id names the same body in both frames only where the log numbers them so; a body given another's id
// (ids counted per frame) would move by that one's motion. Moved back, a body's frame k points must land
// on the surface it showed in frame k - 1: the median distance from up to 64 of them to the nearest of
// those points at most kSameBodyDistance (scans sample a surface a few centimetres apart up close).
constexpr double kSameBodyDistance = 0.5;

bool lands_on_itself(const BodyMotion& m, const std::vector<Eigen::Vector3d>& now) {
  const size_t stride = std::max<size_t>(1, now.size() / 64);
  std::vector<double> nearest;
  for (size_t i = 0; i < now.size(); i += stride) {
    const Eigen::Vector3d x = m.back.topLeftCorner<3, 3>() * now[i] + m.back.topRightCorner<3, 1>();
    double best = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& p : m.seen_before) best = std::min(best, (p - x).squaredNorm());
    nearest.push_back(best);
  }
  std::nth_element(nearest.begin(), nearest.begin() + nearest.size() / 2, nearest.end());
  return std::sqrt(nearest[nearest.size() / 2]) <= kSameBodyDistance;
}

void check_ids(const LogFrames& log, const io::FrameData& f) {
  if (f.instance.size() != f.points())
    throw Error("time reversal needs per-point instance ids (flow_instance_id), which '" + log.name + "' frame " +
                f.timestamp + " does not have");
}

}  // namespace

std::vector<size_t> reversed_window_indices(size_t k, uint32_t num_frames, size_t total) {
  if (k == 0 || k >= total)
    throw Error("time reversal: frame " + std::to_string(k) + " has no previous frame to flow back to");
  std::vector<size_t> w;
  for (int64_t i = int64_t(k) + int64_t(num_frames) - 2; i >= int64_t(k) - 1; --i)
    w.push_back(std::min<size_t>(size_t(i), total - 1));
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
    throw Error("time reversal: frame " + std::to_string(k) + " of '" + log.name +
                "' has no previous frame to flow back to");
  const io::FrameData& before = log.frames[k - 1];
  io::FrameData now = log.frames[k];
  check_ids(log, before);
  check_ids(log, now);
  if (before.flow.size() != before.lidar.size())
    throw Error("time reversal: '" + log.name + "' frame " + before.timestamp + " has no ground-truth flow");
  std::map<int32_t, BodyMotion> motions = body_motions(before);
  std::map<int32_t, std::vector<Eigen::Vector3d>> bodies_now;
  for (size_t i = 0; i < now.points(); ++i)
    if (now.instance[i] != 0 && point(now.lidar, i).allFinite())
      bodies_now[now.instance[i]].push_back(point(now.lidar, i));
  for (const auto& [id, points] : bodies_now)
    if (motions.count(id) && !lands_on_itself(motions.at(id), points)) motions.erase(id);
  // The ego's own motion from frame k to frame k - 1: a static point's whole flow.
  const Eigen::Matrix4d still = pose_of(before).inverse() * pose_of(now);
  const std::vector<uint8_t> forward_valid = now.flow_is_valid;  // a point the log does not vouch for stays so
  now.flow.assign(now.lidar.size(), 0.f);
  now.flow_is_valid.assign(now.points(), 0);
  for (size_t i = 0; i < now.points(); ++i) {
    const Eigen::Vector3d x = point(now.lidar, i);
    const auto body = motions.find(now.instance[i]);
    if (!x.allFinite() || (!forward_valid.empty() && !forward_valid[i]) ||
        (now.instance[i] != 0 && body == motions.end()))
      continue;
    const Eigen::Matrix4d& back = now.instance[i] == 0 ? still : body->second.back;
    const Eigen::Vector3d moved = back.topLeftCorner<3, 3>() * x + back.topRightCorner<3, 1>();
    for (int c = 0; c < 3; ++c) now.flow[3 * i + c] = float(moved[c] - x[c]);
    now.flow_is_valid[i] = 1;
  }
  return now;
}

std::vector<io::FrameData> reversed_log(const LogFrames& log) {
  const size_t n = log.frames.size();
  std::vector<io::FrameData> out;
  size_t labelled = 0;
  for (size_t r = 0; r < n; ++r) {
    const size_t k = n - 1 - r;
    const bool labelled_pair = k >= 1 && can_reverse(log, k - 1);
    io::FrameData f = labelled_pair ? backward_truth(log, k) : log.frames[k];
    if (!labelled_pair) {  // unlabelled: nothing may ask for it to be scored either
      f.flow.clear();
      f.flow_is_valid.clear();
      f.flow_category_indices.clear();
      f.instance.clear();
      f.eval_mask.clear();
    } else {
      ++labelled;
    }
    f.timestamp = log.frames[r].timestamp;
    out.push_back(std::move(f));
  }
  if (labelled == 0 && n > 1)
    throw Error(
        "time reversal needs two consecutive frames that both carry per-point instance ids "
        "(flow_instance_id) and the first ground-truth flow; '" +
        log.name + "' has no such pair");
  return out;
}

}  // namespace flow4d::train
