// flow4d::evaluate_flow_file: the eval module's report in the public vocabulary.
#include "flow4d/metrics.h"

#include "eval/evaluate_log.h"

namespace flow4d {

namespace {

ThreeWayEpe three_way(const eval::ThreeWay& t) { return {t.fd, t.bs, t.fs, t.three_way(), t.iou}; }

}  // namespace

MetricsReport evaluate_flow_file(const std::string& prediction, const std::string& ground_truth) {
  const eval::Report r = eval::evaluate(prediction, ground_truth);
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

}  // namespace flow4d
