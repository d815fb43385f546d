#pragma once
// Scoring a flow file against a log's ground truth, frame by frame.
#include <array>
#include <span>
#include <string>
#include <vector>

#include "eval/metrics.h"
#include "formats/h5log.h"

namespace flow4d::eval {

// Pose flow T p - p of a frame's points towards the next frame (the same transform the model warps with).
std::vector<float> pose_flow(std::span<const float> xyz, const std::array<float, 16>& pose,
                             const std::array<float, 16>& next_pose);
std::vector<float> pose_flow(const io::FrameData& frame, const io::FrameData& next);

// Adds one frame to `report`: `pred` (3 per point of f) against f's ground truth (f read with truth),
// on the points that are not ground and, where the log has an eval_mask, inside it.
void score_frame(const io::FrameData& f, const io::FrameData& next, std::span<const float> pred, Report& report);

// Every frame of `pred_path` that the log has ground truth for. Throws when none match. With `result`,
// `pred_path` is a log holding in-log results: the flow is that dataset in each frame.
Report evaluate(const std::string& pred_path, const std::string& gt_path, const std::string& result = {});

// The frames of every (prediction, log) pair scored into one report, as if they were one log: frame means
// over all their frames (OpenSceneFlow's aggregation over a split), points and buckets pooled. Throws
// naming the pair when a log has no scorable frame, or when the lists differ in length or are empty.
Report evaluate_logs(const std::vector<std::string>& pred_paths, const std::vector<std::string>& gt_paths,
                     const std::string& result = {});

}  // namespace flow4d::eval
