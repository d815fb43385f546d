#include "train/run_log.h"

#include <fstream>
#include <sstream>

#include "io/output_path.h"
#include "train/curves.h"

namespace flow4d::train {

namespace {
std::vector<double> fields(const std::string& line) {
  std::vector<double> v;
  std::stringstream s(line);
  std::string f;
  std::getline(s, f, ',');  // the kind
  while (std::getline(s, f, ',')) v.push_back(f.empty() ? 0.0 : std::stod(f));
  return v;
}

// The loss averaged over the `window` steps up to each step: the raw loss of one sample is noisy.
Curve running_mean(const std::vector<StepRecord>& steps, size_t window) {
  Curve c{"MEAN OF " + std::to_string(window), {}, 255, 190, 60};
  double sum = 0;
  for (size_t i = 0; i < steps.size(); ++i) {
    sum += steps[i].loss;
    if (i >= window) sum -= steps[i - window].loss;
    c.points.push_back({double(steps[i].step + 1), sum / double(std::min(i + 1, window))});
  }
  return c;
}
}  // namespace

void RunLog::resume(int64_t step) {
  std::ifstream in(csv_);
  std::string line;
  while (std::getline(in, line)) {
    try {
      const std::vector<double> v = fields(line);
      if (line.rfind("train,", 0) == 0 && v.size() >= 6 && v[0] < double(step)) {
        StepRecord r{int64_t(v[0]), v[1], v[2], v[3], v[4], int64_t(v[5])};
        for (size_t k = 0; k < 3 && 12 + k < v.size(); ++k) r.group_mean[k] = v[12 + k];  // absent in older records
        steps_.push_back(r);
      } else if (line.rfind("val,", 0) == 0 && v.size() >= 12 && v[0] <= double(step))
        vals_.push_back({int64_t(v[0]), v[6], v[7], v[8], v[9], v[10], v[11]});
    } catch (const std::logic_error&) {  // the header, or a row cut short by a kill: not part of the record
    }
  }
}

void RunLog::add(int64_t step, const eval::Report& v) {
  const eval::ThreeWay& t = v.frame_mean;
  vals_.push_back({step, t.three_way(), t.fd, t.bs, t.fs, t.iou, v.bucketed_summary.mean_dynamic});
}

void RunLog::write() const {
  std::ostringstream s;
  s.precision(9);
  s << kHeader << '\n';
  for (const StepRecord& r : steps_)
    s << "train," << r.step << ',' << r.loss << ',' << r.lr << ',' << r.grad_norm << ',' << r.seconds << ',' << r.points
      << ",,,,,,," << r.group_mean[0] << ',' << r.group_mean[1] << ',' << r.group_mean[2] << '\n';
  for (const ValidationRecord& v : vals_)
    s << "val," << v.step << ",,,,,," << v.three_way << ',' << v.fd << ',' << v.bs << ',' << v.fs << ',' << v.iou << ','
      << v.bucketed_dynamic << ",,,\n";
  // The run's own record, rewritten whole (the run's start refused a CSV or PNG that is not its own).
  io::write_file_atomically(csv_, s.str(), io::Existing::replace);

  Curve raw{"LOSS", {}, 90, 130, 200};
  for (const StepRecord& r : steps_) raw.points.push_back({double(r.step + 1), r.loss});
  std::vector<Panel> panels = {{"TRAINING LOSS (" + loss_name_ + ")", {raw, running_mean(steps_, 50)}}};
  if (!vals_.empty()) {
    Curve epe{"3-WAY EPE M", {}, 255, 190, 60}, fd{"EPE FD M", {}, 240, 80, 80}, iou{"DYN IOU", {}, 90, 200, 120},
        bucketed{"BUCKETED DYN", {}, 200, 120, 255};
    for (const ValidationRecord& v : vals_) {
      epe.points.push_back({double(v.step), v.three_way});
      fd.points.push_back({double(v.step), v.fd});
      iou.points.push_back({double(v.step), v.iou});
      bucketed.points.push_back({double(v.step), v.bucketed_dynamic});
    }
    panels.push_back({"VALIDATION", {epe, fd, iou, bucketed}});
  }
  const io::Image img = plot_curves(panels);
  io::write_png(png_, img, io::Existing::replace);
}

}  // namespace flow4d::train
