// flow4d::evaluate_flow_file: the eval module's report in the public vocabulary.
#include "flow4d/metrics.h"

#include "eval/evaluate_log.h"
#include "flow4d/error.h"

namespace flow4d {

namespace {

ThreeWayEpe three_way(const eval::ThreeWay& t) { return {t.fd, t.bs, t.fs, t.three_way(), t.iou}; }

MetricsReport public_report(const eval::Report& r) {
  MetricsReport m;
  m.frames = r.frames;
  m.frame_mean = three_way(r.frame_mean);
  m.count_weighted = three_way(r.count_weighted);
  for (int c = 0; c < eval::kMetaClasses; ++c) {
    m.classes[c] = eval::meta_class_name(c);
    m.static_epe[c] = r.bucketed_summary.static_epe[c];
    m.dynamic_epe[c] = r.bucketed_summary.dynamic_epe[c];
  }
  m.mean_static = r.bucketed_summary.mean_static;
  m.mean_dynamic = r.bucketed_summary.mean_dynamic;
  m.table = r.table();
  m.json = r.json();
  return m;
}

}  // namespace

MetricsReport evaluate_flow_file(const std::string& prediction, const std::string& ground_truth) {
  return public_report(eval::evaluate(prediction, ground_truth));
}

MetricsReport evaluate_flow_files(const std::vector<std::string>& predictions, const std::vector<std::string>& ground_truths) {
  return public_report(eval::evaluate_logs(predictions, ground_truths));
}

MetricsReport evaluate_frames(std::span<const EvalFrame> frames) {
  if (frames.empty()) throw Error("evaluate_frames: no frame to evaluate");
  eval::Report r;
  for (const EvalFrame& f : frames) {
    const eval::FrameInput in{f.points, f.flow, f.gt_flow, f.pose_flow, f.flow_is_valid, f.flow_category_indices, f.mask};
    r.add(eval::three_way_frame(in), eval::bucketed_frame(in));
  }
  r.finish();
  return public_report(r);
}

std::vector<float> pose_flow(std::span<const float> points, const std::array<float, 16>& pose,
                             const std::array<float, 16>& next_pose) {
  return eval::pose_flow(points, pose, next_pose);
}

}  // namespace flow4d
