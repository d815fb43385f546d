#include "eval/metrics.h"

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "flow4d/error.h"

namespace flow4d::eval {

namespace {

double norm3(const float* a, const float* b) {
  const double x = double(a[0]) - b[0], y = double(a[1]) - b[1], z = double(a[2]) - b[2];
  return std::sqrt(x * x + y * y + z * z);
}
bool finite3(const float* a) { return std::isfinite(a[0]) && std::isfinite(a[1]) && std::isfinite(a[2]); }

// The points both metrics look at: in the mask, with valid and finite ground truth, within 35 m. A point
// there whose prediction is not finite is an error (check() refuses the frame), never a perfect point.
bool evaluated(const FrameInput& f, size_t i) {
  const float* p = &f.points[3 * i];
  if (!f.mask.empty() && !f.mask[i]) return false;
  if (!f.valid[i]) return false;
  if (!finite3(p) || !finite3(&f.gt[3 * i]) || !finite3(&f.pose_flow[3 * i])) return false;
  return std::sqrt(double(p[0]) * p[0] + double(p[1]) * p[1]) <= kRadius;
}

void check(const FrameInput& f) {
  const size_t n = f.points.size() / 3;
  if (f.points.size() % 3 || f.pred.size() != 3 * n || f.gt.size() != 3 * n || f.pose_flow.size() != 3 * n ||
      f.valid.size() != n || f.category.size() != n || (!f.mask.empty() && f.mask.size() != n))
    throw Error("evaluation: prediction, ground truth and masks disagree on the number of points");
  size_t bad = 0;
  for (size_t i = 0; i < n; ++i) bad += !finite3(&f.pred[3 * i]) && evaluated(f, i);
  if (bad)
    throw Error("evaluation: the prediction has non-finite flow at " + std::to_string(bad) +
                " evaluated point(s); a NaN or Inf prediction is an error, not a perfect point");
}

}  // namespace

ThreeWay three_way_frame(const FrameInput& f) {
  check(f);
  ThreeWay t;
  for (size_t i = 0; i < f.points.size() / 3; ++i) {
    if (!evaluated(f, i)) continue;
    const float *pred = &f.pred[3 * i], *gt = &f.gt[3 * i], *pose = &f.pose_flow[3 * i];
    const bool gt_dyn = norm3(gt, pose) >= kDynamic, pred_dyn = norm3(pred, pose) >= kDynamic;
    const bool fg = f.category[i] != 0;
    const double epe = norm3(pred, gt);
    if (fg && gt_dyn) t.n_fd++, t.sum_fd += epe;
    if (!fg && !gt_dyn) t.n_bs++, t.sum_bs += epe;
    if (fg && !gt_dyn) t.n_fs++, t.sum_fs += epe;
    t.tp += gt_dyn && pred_dyn;
    t.fp += !gt_dyn && pred_dyn;
    t.fn += gt_dyn && !pred_dyn;
  }
  // An empty subset contributes 0.0 (OpenSceneFlow's convention, reproduced on purpose).
  t.fd = t.n_fd ? t.sum_fd / t.n_fd : 0.0;
  t.bs = t.n_bs ? t.sum_bs / t.n_bs : 0.0;
  t.fs = t.n_fs ? t.sum_fs / t.n_fs : 0.0;
  t.iou = double(t.tp) / (double(t.tp + t.fp + t.fn) + 1e-6);
  return t;
}

const char* meta_class_name(int c) {
  static const char* names[] = {"BACKGROUND", "CAR", "OTHER_VEHICLES", "PEDESTRIAN", "WHEELED_VRU"};
  return c >= 0 && c < kMetaClasses ? names[c] : "?";
}

int meta_class_of(uint8_t cat) {
  switch (cat) {
    case 0:
      return kBackground;
    case 19:
      return kCar;  // REGULAR_VEHICLE
    case 6:
    case 11:
    case 18:
    case 25:
    case 26:
    case 27:
    case 2:
    case 7:
    case 20:
      return kOtherVehicles;  // BOX_TRUCK, LARGE_VEHICLE, RAILED_VEHICLE, TRUCK, TRUCK_CAB, VEHICULAR_TRAILER, ARTICULATED_BUS, BUS, SCHOOL_BUS
    case 17:
    case 23:
    case 28:
    case 16:
      return kPedestrian;  // PEDESTRIAN, STROLLER, WHEELCHAIR, OFFICIAL_SIGNALER
    case 3:
    case 4:
    case 14:
    case 15:
    case 29:
    case 30:
      return kWheeledVru;  // BICYCLE, BICYCLIST, MOTORCYCLE, MOTORCYCLIST, WHEELED_DEVICE, WHEELED_RIDER
    default:
      return -1;  // signs, barrels, cones, animals, ... are not evaluated
  }
}

int speed_bucket(double speed) {
  if (speed >= 2.0) return kBuckets - 1;
  for (int b = 1; b < kBuckets; ++b)           // edges linspace(0, 2, 51): bucket b is [edge_b-1, edge_b)
    if (speed < b * (2.0 / 50)) return b - 1;  // numpy.linspace(0, 2, 51) edges: i * step
  return kBuckets - 2;
}

void Bucketed::add(const Bucketed& o) {
  for (int c = 0; c < kMetaClasses; ++c)
    for (int b = 0; b < kBuckets; ++b) {
      cells[c][b].count += o.cells[c][b].count;
      cells[c][b].epe_sum += o.cells[c][b].epe_sum;
      cells[c][b].speed_sum += o.cells[c][b].speed_sum;
    }
}

Bucketed bucketed_frame(const FrameInput& f) {
  check(f);
  Bucketed out;
  for (size_t i = 0; i < f.points.size() / 3; ++i) {
    if (!evaluated(f, i)) continue;
    const int c = meta_class_of(f.category[i]);
    if (c < 0) continue;
    float pred_rel[3], gt_rel[3];
    for (int a = 0; a < 3; ++a) {
      pred_rel[a] = f.pred[3 * i + a] - f.pose_flow[3 * i + a];
      gt_rel[a] = f.gt[3 * i + a] - f.pose_flow[3 * i + a];
    }
    const float zero[3] = {0, 0, 0};
    const double speed = norm3(gt_rel, zero);
    const int b = c == kBackground ? 0 : speed_bucket(speed);  // background: all in the static bucket
    BucketCell& cell = out.cells[c][b];
    cell.count++;
    cell.epe_sum += norm3(pred_rel, gt_rel);
    cell.speed_sum += speed;
  }
  return out;
}

BucketedSummary summarize(const Bucketed& bk) {
  BucketedSummary s;
  double st = 0, dy = 0;
  int n_st = 0, n_dy = 0;
  for (int c = 0; c < kMetaClasses; ++c) {
    const BucketCell& zero = bk.cells[c][0];
    s.static_epe[c] = zero.count ? zero.epe_sum / zero.count : NAN;
    double sum = 0;
    int buckets = 0;
    for (int b = 1; b < kBuckets; ++b) {
      const BucketCell& cell = bk.cells[c][b];
      if (!cell.count) continue;
      const double mean_speed = cell.speed_sum / cell.count;
      sum += (cell.epe_sum / cell.count) / mean_speed;  // normalized by the bucket's mean speed
      ++buckets;
    }
    s.dynamic_epe[c] = buckets ? sum / buckets : NAN;
    if (!std::isnan(s.static_epe[c])) st += s.static_epe[c], ++n_st;
    if (!std::isnan(s.dynamic_epe[c])) dy += s.dynamic_epe[c], ++n_dy;
  }
  s.mean_static = n_st ? st / n_st : NAN;
  s.mean_dynamic = n_dy ? dy / n_dy : NAN;
  return s;
}

void Directions::add(const Directions& other) {
  for (int c = 0; c < kMetaClasses; ++c) {
    DirectionCell& a = cells[c];
    const DirectionCell& b = other.cells[c];
    a.count += b.count, a.across += b.across;
    a.length_ratio_sum += b.length_ratio_sum, a.cosine_sum += b.cosine_sum;
  }
}

Directions directions_frame(const FrameInput& f) {
  check(f);
  Directions out;
  for (size_t i = 0; i < f.points.size() / 3; ++i) {
    if (!evaluated(f, i)) continue;
    const int c = meta_class_of(f.category[i]);
    if (c <= kBackground) continue;
    double pred_rel[3], gt_rel[3], dot = 0, pred_len = 0, gt_len = 0;
    for (int a = 0; a < 3; ++a) {
      pred_rel[a] = double(f.pred[3 * i + a]) - f.pose_flow[3 * i + a];
      gt_rel[a] = double(f.gt[3 * i + a]) - f.pose_flow[3 * i + a];
      dot += pred_rel[a] * gt_rel[a];
      pred_len += pred_rel[a] * pred_rel[a];
      gt_len += gt_rel[a] * gt_rel[a];
    }
    pred_len = std::sqrt(pred_len), gt_len = std::sqrt(gt_len);
    if (gt_len < kDynamic) continue;
    const double cosine = pred_len > 0 ? dot / (pred_len * gt_len) : 0.0;
    DirectionCell& cell = out.cells[c];
    cell.count++;
    cell.length_ratio_sum += pred_len / gt_len;
    cell.cosine_sum += cosine;
    cell.across += pred_len >= 0.01 && std::abs(cosine) < kAcrossCosine;
  }
  return out;
}

void Report::add(const ThreeWay& t, const Bucketed& b, const Directions& d) {
  per_frame_.push_back(t);
  bucketed.add(b);
  directions.add(d);
  ++frames;
}

void Report::finish() {
  ThreeWay m, w;
  for (const ThreeWay& t : per_frame_) {
    m.fd += t.fd, m.bs += t.bs, m.fs += t.fs, m.iou += t.iou;
    w.n_fd += t.n_fd, w.n_bs += t.n_bs, w.n_fs += t.n_fs;
    w.sum_fd += t.sum_fd, w.sum_bs += t.sum_bs, w.sum_fs += t.sum_fs;
    w.tp += t.tp, w.fp += t.fp, w.fn += t.fn;
  }
  const double n = per_frame_.empty() ? 1.0 : double(per_frame_.size());
  m.fd /= n, m.bs /= n, m.fs /= n, m.iou /= n;
  m.n_fd = w.n_fd, m.n_bs = w.n_bs, m.n_fs = w.n_fs;
  w.fd = w.n_fd ? w.sum_fd / w.n_fd : 0.0;
  w.bs = w.n_bs ? w.sum_bs / w.n_bs : 0.0;
  w.fs = w.n_fs ? w.sum_fs / w.n_fs : 0.0;
  w.iou = double(w.tp) / (double(w.tp + w.fp + w.fn) + 1e-6);
  frame_mean = m;
  count_weighted = w;
  bucketed_summary = summarize(bucketed);
}

std::string Report::table() const {
  std::string out;
  char line[256];
  std::snprintf(line, sizeof line,
                "Three-way EPE over %zu frame(s) (m)          EPE_FD    EPE_BS    EPE_FS  Three-way  Dyn.IoU\n",
                frames);
  out += line;
  for (const auto& [name, t] : {std::pair{"mean over frames (OpenSceneFlow)", &frame_mean},
                                std::pair{"count-weighted over points", &count_weighted}}) {
    std::snprintf(line, sizeof line, "  %-40s %8.4f  %8.4f  %8.4f  %9.4f  %7.4f\n", name, t->fd, t->bs, t->fs,
                  t->three_way(), t->iou);
    out += line;
  }
  std::snprintf(line, sizeof line, "  points: %zu foreground dynamic, %zu background static, %zu foreground static\n",
                count_weighted.n_fd, count_weighted.n_bs, count_weighted.n_fs);
  out += line;
  out += "Bucketed Normalized EPE                      static   dynamic (normalized)\n";
  for (int c = 0; c < kMetaClasses; ++c) {
    std::snprintf(line, sizeof line, "  %-40s %8.4f  %8.4f\n", meta_class_name(c), bucketed_summary.static_epe[c],
                  bucketed_summary.dynamic_epe[c]);
    out += line;
  }
  std::snprintf(line, sizeof line, "  %-40s %8.4f  %8.4f\n", "mean", bucketed_summary.mean_static,
                bucketed_summary.mean_dynamic);
  out += line;
  return out;
}

std::string Report::directions_table() const {
  std::string out = "Predicted against true motion (points moving >= 0.05 m)   points   length   cosine   across\n";
  char line[256];
  for (int c = kBackground + 1; c < kMetaClasses; ++c) {
    const DirectionCell& d = directions.cells[c];
    const double n = double(d.count);
    std::snprintf(line, sizeof line, "  %-52s %9zu  %7.3f  %7.3f  %7.3f\n", meta_class_name(c), d.count,
                  d.count ? d.length_ratio_sum / n : NAN, d.count ? d.cosine_sum / n : NAN,
                  d.count ? d.across / n : NAN);
    out += line;
  }
  return out;
}

std::string Report::json() const {
  using nlohmann::json;
  auto num = [](double v) { return std::isnan(v) ? json(nullptr) : json(v); };
  auto tw = [&](const ThreeWay& t) {
    return json{{"EPE_FD", t.fd},       {"EPE_BS", t.bs},      {"EPE_FS", t.fs},      {"three_way", t.three_way()},
                {"dynamic_iou", t.iou}, {"points_FD", t.n_fd}, {"points_BS", t.n_bs}, {"points_FS", t.n_fs}};
  };
  json classes = json::object();
  for (int c = 0; c < kMetaClasses; ++c) {
    json buckets = json::array();
    for (int b = 0; b < kBuckets; ++b) {
      const BucketCell& cell = bucketed.cells[c][b];
      buckets.push_back(cell.count ? json{{"count", cell.count},
                                          {"mean_epe", cell.epe_sum / cell.count},
                                          {"mean_speed", cell.speed_sum / cell.count}}
                                   : json(nullptr));
    }
    classes[meta_class_name(c)] = {{"static", num(bucketed_summary.static_epe[c])},
                                   {"dynamic", num(bucketed_summary.dynamic_epe[c])},
                                   {"buckets", buckets}};
    const DirectionCell& d = directions.cells[c];
    if (c != kBackground)
      classes[meta_class_name(c)]["direction"] = {
          {"points", d.count},
          {"length_ratio", num(d.count ? d.length_ratio_sum / double(d.count) : NAN)},
          {"cosine", num(d.count ? d.cosine_sum / double(d.count) : NAN)},
          {"across", num(d.count ? double(d.across) / double(d.count) : NAN)}};
  }
  return json{{"frames", frames},
              {"three_way", {{"frame_mean", tw(frame_mean)}, {"count_weighted", tw(count_weighted)}}},
              {"bucketed",
               {{"mean_static", num(bucketed_summary.mean_static)},
                {"mean_dynamic", num(bucketed_summary.mean_dynamic)},
                {"classes", classes}}}}
      .dump(2);
}

}  // namespace flow4d::eval
