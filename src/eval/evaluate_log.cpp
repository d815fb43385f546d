#include "eval/evaluate_log.h"

#include <set>

#include "flow4d/error.h"
#include "host_ref/voxelize.h"
#include "model/window_input.h"

namespace flow4d::eval {

std::vector<float> pose_flow(std::span<const float> xyz, const std::array<float, 16>& pose,
                             const std::array<float, 16>& next_pose) {
  if (xyz.size() % 3) throw Error("pose flow: points must be N x 3 floats");
  const core::Transform T = model::relative_transform(pose, next_pose);
  std::vector<float> out(xyz.size());
  for (size_t i = 0; i < xyz.size() / 3; ++i) {
    const auto p = ref::warp_point(T, xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
    for (int a = 0; a < 3; ++a) out[3 * i + a] = p[a] - xyz[3 * i + a];
  }
  return out;
}

std::vector<float> pose_flow(const io::FrameData& frame, const io::FrameData& next) {
  return pose_flow(frame.lidar, frame.pose, next.pose);
}

void score_frame(const io::FrameData& f, const io::FrameData& next, std::span<const float> pred, Report& report) {
  std::vector<uint8_t> mask(f.points(), 1);
  for (size_t k = 0; k < f.points(); ++k) {
    if (!f.ground_mask.empty() && f.ground_mask[k]) mask[k] = 0;
    if (!f.eval_mask.empty() && !f.eval_mask[k]) mask[k] = 0;
  }
  const std::vector<float> pf = pose_flow(f, next);
  const FrameInput in{f.lidar, pred, f.flow, pf, f.flow_is_valid, f.flow_category_indices, mask};
  report.add(three_way_frame(in), bucketed_frame(in), directions_frame(in));
}

namespace {

// Scores every predicted frame of one log into `report` (not finished).
void score_log(const std::string& pred_path, const std::string& gt_path, const std::string& result, Report& report) {
  io::LogReader gt(gt_path);
  io::LogReader pred_file(pred_path);  // fails clearly when the prediction is missing or not HDF5
  const size_t before = report.frames;
  size_t missing_truth = 0;
  const std::set<std::string> predicted(pred_file.frames().begin(), pred_file.frames().end());
  for (size_t i = 0; i + 1 < gt.frames().size(); ++i) {
    if (!predicted.count(gt.frames()[i])) continue;                                        // not predicted: not scored
    if (!result.empty() && !io::has_dataset(pred_path, gt.frames()[i], result)) continue;  // a frame without a result
    const io::FlowFrame pred = io::read_flow(pred_path, gt.frames()[i], result);           // a broken frame is an error
    const io::FrameData f = gt.read(i, true), next = gt.read(i + 1);
    if (f.flow.empty() || f.flow_is_valid.empty() || f.flow_category_indices.empty()) {
      ++missing_truth;
      continue;
    }
    if (pred.flow.size() != f.lidar.size())
      throw Error("prediction for frame " + f.timestamp + " has " + std::to_string(pred.flow.size() / 3) +
                  " rows, the log " + std::to_string(f.points()));
    try {
      score_frame(f, next, pred.flow, report);
    } catch (const Error& e) {
      throw Error("'" + pred_path + "' frame " + f.timestamp + ": " + e.what());
    }
  }
  if (report.frames == before)
    throw Error("no frame of '" + pred_path + "' has ground truth in '" + gt_path + "'" +
                (missing_truth ? " (" + std::to_string(missing_truth) + " predicted frame(s) lack flow labels)" : ""));
}

}  // namespace

Report evaluate(const std::string& pred_path, const std::string& gt_path, const std::string& result) {
  return evaluate_logs({pred_path}, {gt_path}, result);
}

Report evaluate_logs(const std::vector<std::string>& pred_paths, const std::vector<std::string>& gt_paths,
                     const std::string& result) {
  if (pred_paths.empty() || pred_paths.size() != gt_paths.size())
    throw Error("evaluate: " + std::to_string(pred_paths.size()) + " prediction(s) for " +
                std::to_string(gt_paths.size()) + " log(s); give one prediction per log");
  Report report;
  for (size_t i = 0; i < pred_paths.size(); ++i) score_log(pred_paths[i], gt_paths[i], result, report);
  report.finish();
  return report;
}

}  // namespace flow4d::eval
