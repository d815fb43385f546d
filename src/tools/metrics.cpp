// flow4d::evaluate_flow_file: the eval module's report in the public vocabulary.
#include "flow4d/metrics.h"

#include <filesystem>

#include "core/rigid.h"
#include "eval/evaluate_log.h"
#include "flow4d/dataset.h"
#include "flow4d/error.h"
#include "io/output_path.h"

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
  m.directions = r.directions_table();
  return m;
}

// A directory of ground-truth logs, each with the prediction `flow4d infer --dataset DIR --out-dir PRED`
// wrote for it; otherwise the two lists, paired in order.
void pair_logs(std::vector<std::string>& preds, std::vector<std::string>& gts) {
  namespace fs = std::filesystem;
  if (gts.size() != 1 || !fs::is_directory(gts[0])) {
    if (preds.size() != gts.size())
      throw Error("eval: " + std::to_string(preds.size()) + " --pred file(s) for " + std::to_string(gts.size()) +
                  " --gt log(s): give one prediction per log, or --gt DIR --pred OUT_DIR");
    return;
  }
  if (preds.size() != 1 || !fs::is_directory(preds[0]))
    throw Error("eval: --gt is a directory, so --pred must be the --out-dir that infer --dataset wrote");
  const DatasetOptions d{gts[0], preds[0]};
  gts.clear();
  preds.clear();
  std::vector<std::string> names;
  try {
    names = shard_logs(d);  // names within the directory
  } catch (const Error&) {  // its message speaks of --dataset
    throw Error("eval: --gt '" + d.dir + "' holds no .h5 log");
  }
  for (const std::string& name : names) {
    const std::string log = (fs::path(d.dir) / name).string();
    gts.push_back(log);
    preds.push_back(dataset_output(d, log));
    if (!fs::exists(preds.back())) throw Error("eval: no prediction for " + log + " (expected " + preds.back() + ")");
  }
}

}  // namespace

MetricsReport evaluate_split(const SplitEvalOptions& o) {
  std::vector<std::string> preds = o.predictions, gts = o.ground_truths;
  pair_logs(preds, gts);
  if (!o.json.empty()) {
    io::Inputs inputs(preds);  // never written over, --force or not
    inputs.add(gts);
    io::check_output_path(o.json, o.force, inputs);
  }
  MetricsReport r = public_report(eval::evaluate_logs(preds, gts, o.result));
  r.logs = gts.size();
  if (!o.json.empty()) io::write_file_atomically(o.json, r.json + "\n", io::existing_for(o.force));
  return r;
}

MetricsReport evaluate_flow_file(const std::string& prediction, const std::string& ground_truth) {
  return public_report(eval::evaluate(prediction, ground_truth));
}

MetricsReport evaluate_flow_files(const std::vector<std::string>& predictions,
                                  const std::vector<std::string>& ground_truths) {
  return public_report(eval::evaluate_logs(predictions, ground_truths));
}

MetricsReport evaluate_frames(std::span<const EvalFrame> frames) {
  if (frames.empty()) throw Error("evaluate_frames: no frame to evaluate");
  eval::Report r;
  for (const EvalFrame& f : frames) {
    const eval::FrameInput in{f.points, f.flow, f.gt_flow, f.pose_flow, f.flow_is_valid, f.flow_category_indices,
                              f.mask};
    r.add(eval::three_way_frame(in), eval::bucketed_frame(in));
  }
  r.finish();
  return public_report(r);
}

std::vector<float> pose_flow(std::span<const float> points, const std::array<float, 16>& pose,
                             const std::array<float, 16>& next_pose) {
  // predict's rule for poses (core/rigid.h): a pose that is not rigid is no vehicle's motion, and its flow
  // would be finite nonsense (a scaling, a shear), or NaN for a singular pose.
  core::check_rigid(pose, "pose_flow: pose");
  core::check_rigid(next_pose, "pose_flow: next_pose");
  return eval::pose_flow(points, pose, next_pose);
}

}  // namespace flow4d
