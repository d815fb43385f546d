#pragma once
// A training run's record: a CSV with one row per step and one per validation, and the learning curves
// drawn from it (curves.h), both rewritten whole every --log-every steps and at each checkpoint; a resumed
// run takes up only the rows before its checkpoint's step, so the record never holds a step twice.
#include <string>
#include <vector>

#include "eval/metrics.h"
#include "train/trainer.h"

namespace flow4d::train {

struct ValidationRecord {
  int64_t step = 0;
  double three_way = 0, fd = 0, bs = 0, fs = 0, iou = 0, bucketed_dynamic = 0;
};

class RunLog {
 public:
  // `loss_name` titles the loss panel ("DEFLOW", "DEFLOW-RELATIVE").
  RunLog(std::string csv_path, std::string png_path, std::string loss_name = "DEFLOW")
      : csv_(std::move(csv_path)), png_(std::move(png_path)), loss_name_(std::move(loss_name)) {}
  static constexpr const char* kHeader =
      "kind,step,loss,lr,grad_norm,seconds,points,three_way_epe,epe_fd,epe_bs,epe_fs,dynamic_iou,bucketed_dynamic,"
      "loss_slow,loss_mid,loss_fast";
  // Takes up an earlier run's rows before `step` (a resumed run continues its record).
  void resume(int64_t step);
  void add(const StepRecord& r) { steps_.push_back(r); }
  void add(int64_t step, const eval::Report& v);
  void write() const;

  const std::vector<StepRecord>& steps() const { return steps_; }
  const std::vector<ValidationRecord>& validations() const { return vals_; }

 private:
  std::string csv_, png_, loss_name_;
  std::vector<StepRecord> steps_;
  std::vector<ValidationRecord> vals_;
};

}  // namespace flow4d::train
