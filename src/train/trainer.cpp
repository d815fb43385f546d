#include "train/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <cstdio>
#include <numeric>
#include <random>

#include "core/half.h"
#include "eval/evaluate_log.h"
#include "formats/h5log.h"
#include "flow4d/error.h"
#include "cpu/network.h"
#include "train/adam.h"
#include "train/deflow_loss.h"
#include "train/network.h"
#include "io/output_path.h"
#include "io/safetensors.h"
#include "model/weights.h"
#include "train/checkpoint.h"
#include "train/run_log.h"
#include "train/run_model.h"
#include "train/sample.h"
#include "train/time_reversal.h"

namespace flow4d::train {

namespace {

namespace rt = train;
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
std::string number(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

// Every (log, target) pair, in a seeded shuffle that changes each epoch (shuffled once per epoch, not
// once per step).
class SampleOrder {
 public:
  std::vector<std::pair<size_t, size_t>> pairs;
  uint32_t seed = 1;
  std::pair<size_t, size_t> at(int64_t step) {
    const int64_t n = int64_t(pairs.size()), epoch = step / n;
    if (epoch != epoch_) {
      perm_.resize(pairs.size());
      std::iota(perm_.begin(), perm_.end(), size_t(0));
      std::mt19937_64 rng(uint64_t(seed) * 0x9E3779B97F4A7C15ull + uint64_t(epoch));
      std::shuffle(perm_.begin(), perm_.end(), rng);
      epoch_ = epoch;
    }
    return pairs[perm_[size_t(step % n)]];
  }

 private:
  int64_t epoch_ = -1;
  std::vector<size_t> perm_;
};

rt::ParamSet<float> as_param_set(const rt::ParamMap<float>& m) {
  rt::ParamSet<float> s;
  for (const auto& [key, t] : m) {
    rt::Rows<float> r(1, Eigen::Index(t.data.size()));
    std::copy(t.data.begin(), t.data.end(), r.data());
    s[key] = std::move(r);
  }
  return s;
}
void copy_into(const rt::ParamSet<float>& s, rt::ParamMap<float>& m) {
  for (auto& [key, t] : m) {
    const rt::Rows<float>& r = s.at(key);
    std::copy(r.data(), r.data() + r.size(), t.data.begin());
  }
}

std::map<std::string, std::string> run_description(const TrainRun& o) {
  std::string logs;
  for (const std::string& l : o.train_logs) {
    if (!logs.empty()) logs += ';';
    logs += std::filesystem::path(l).filename().string();
  }
  std::map<std::string, std::string> d = {
      {"train_logs", logs},
      {"seed", std::to_string(o.seed)},
      {"augment", !o.mirror  ? "0"
                  : o.rotate ? "1"
                             : "mirror"},
      {"init", o.init.empty() ? "random" : std::filesystem::path(o.init).filename().string()},
      {"lr", std::to_string(o.lr)},
      {"clip", std::to_string(o.clip)},
      {"warmup", std::to_string(o.warmup)},
      {"schedule", o.cosine ? "cosine" : "constant"},
      {"batch", std::to_string(o.batch)}};
  describe_model(o.config, d);
  // Only a run that changed it records the loss, so checkpoints written before the choice existed resume.
  if (o.weighting == rt::DeflowWeighting::relative) d["loss"] = "deflow-relative";
  if (o.reverse_time) d["reverse_time"] = "1";
  if (o.cosine) {  // the cosine's shape depends on where it ends; a constant rate lets a run be extended
    d["steps"] = std::to_string(o.steps);
    d["lr_min"] = std::to_string(o.lr_min);
  }
  return d;
}

// Checked before any work: a log with no pair that can be read backwards (no instance ids) would train
// forward only, without a word.
void refuse_logs_without_instances(const std::vector<LogFrames>& logs) {
  for (const LogFrames& log : logs) {
    bool any = false;
    for (size_t t = 0; t + 1 < log.frames.size() && !any; ++t) any = can_reverse(log, t);
    if (!any)
      throw Error(
          "train: --reverse-time needs two consecutive frames that both carry per-point instance ids "
          "(flow_instance_id), the first with ground-truth flow; '" +
          log.name + "' has no such pair");
  }
}

class Trainer {
 public:
  Trainer(const TrainRun& o, core::TensorMap weights)
      : o_(o), net_(o.config, weights), adam_(rt::AdamOptions{.lr = o.lr}) {
    for (const std::string& p : o.train_logs) train_.push_back(load_log(p));
    if (o.reverse_time) refuse_logs_without_instances(train_);
    for (const std::string& p : o.val_logs) val_.push_back(load_log(p));
    order_.seed = o.seed;
    for (size_t l = 0; l < train_.size(); ++l)
      for (size_t t = 0; t < targets_of(train_[l]); ++t) order_.pairs.push_back({l, t});
    if (order_.pairs.empty()) throw Error("train: the training logs hold no frame with a successor");
    schedule_ = {o.cosine ? rt::LrSchedule::Kind::cosine : rt::LrSchedule::Kind::constant, o.lr, o.lr_min, o.steps,
                 o.warmup};
  }

  void restore(const Checkpoint& c) {
    net_ = rt::TrainableFlow4D<float>(o_.config, c.weights);
    adam_.load_state(c.adam);
  }
  Checkpoint snapshot(int64_t step) const {
    return {net_.export_weights(), adam_.state(), step, run_description(o_), o_.config};
  }

  // A sample the network cannot take (a batch of one row for a BatchNorm) is recorded as a skipped step
  // (loss NaN) rather than ending the run: the data order is fixed, so a resumed run would meet it again.
  StepRecord step(int64_t s, TrainSummary& sum) {
    diverged_.clear();
    try {
      return attempt(s, sum);
    } catch (const Error& e) {
      std::fprintf(stderr, "\ntrain: step %lld skipped: %s\n", (long long)s, e.what());
      return {s, std::nan(""), schedule_.at(s), std::nan(""), 0, 0};
    }
  }

  // Sample q of the data order: its loss, the points in it, and its gradient. A usable sample (finite loss
  // and gradient, some points) also updates the running statistics, as a training forward does in PyTorch.
  struct SampleGrad {
    double loss = std::nan("");
    int64_t points = 0;
    std::array<double, 3> group_mean{};
    rt::ParamSet<float> grads;
    std::string diverged;  // a loss or gradient that is not finite on a sample with points: the run must stop
    bool usable() const { return std::isfinite(loss) && points > 0; }
  };
  SampleGrad sample_gradient(int64_t q, TrainSummary& sum) {
    const auto t0 = Clock::now();
    const auto [log, target] = order_.at(q);
    std::mt19937_64 rng(uint64_t(o_.seed) * 0xD1B54A32D192ED03ull + uint64_t(q));
    Augmentation a = o_.mirror ? Augmentation::draw(rng, o_.rotate) : Augmentation::none();
    // Drawn last, so runs without it keep their draws; a log's last pair has no ids and stays forward.
    a.reverse = o_.reverse_time && (rng() & 1) != 0 && can_reverse(train_[log], target);
    const TrainSample sample = make_sample(train_[log], target, o_.config, a);
    rt::Flow4DCache<float> cache;
    const rt::Rows<float> residual = net_.forward(sample.input, cache, rt::Mode::Train);
    std::vector<uint8_t> valid = sample.valid;
    for (size_t i = 0; i < valid.size(); ++i)
      valid[i] = valid[i] && cache.geometry.pc0_site[i] >= 0;  // out of range: no prediction
    const rt::DeflowLoss<float> loss =
        rt::deflow_loss<float>(residual, sample.gt_residual.cast<float>(), valid, o_.weighting);
    const auto t1 = Clock::now();
    SampleGrad g{loss.loss, loss.group_count[0] + loss.group_count[1] + loss.group_count[2], loss.group_mean,
                 as_param_set(net_.backward(cache, loss.dpred))};
    double squares = 0;
    for (const auto& [key, r] : g.grads) squares += double(r.squaredNorm());
    // Finite weights and labels give a finite loss and gradient: anything else is an overflow of the weights.
    if (g.points > 0 && !std::isfinite(g.loss))
      g.diverged = "the loss is " + number(g.loss);
    else if (g.points > 0 && !std::isfinite(squares))
      g.diverged = "the loss is finite but its gradient is not";
    if (!std::isfinite(squares)) g.loss = std::nan("");
    if (g.usable()) net_.update_running_stats(cache);
    sum.forward_s += std::chrono::duration<double>(t1 - t0).count();
    sum.backward_s += seconds_since(t1);
    return g;
  }

  // One optimizer step over samples s * batch .. s * batch + batch - 1: the mean of the usable samples'
  // gradients, clipped, then Adam. A step with no usable sample is not applied (Adam's momentum would
  // still move); one sample the network cannot take is left out of its batch.
  StepRecord attempt(int64_t s, TrainSummary& sum) {
    const auto t0 = Clock::now();
    rt::ParamSet<float> grads;
    double loss = 0;
    std::array<double, 3> groups{};
    int64_t points = 0, used = 0;
    for (int64_t j = 0; j < o_.batch; ++j) {
      SampleGrad g;
      try {
        g = sample_gradient(s * o_.batch + j, sum);
      } catch (const Error& e) {
        if (o_.batch == 1) throw;
        std::fprintf(stderr, "\ntrain: sample %lld of step %lld left out: %s\n", (long long)j, (long long)s, e.what());
      }
      if (!g.diverged.empty() && diverged_.empty())
        diverged_ = o_.batch == 1 ? g.diverged : g.diverged + " (sample " + std::to_string(j) + " of the step)";
      if (!g.usable()) continue;
      ++used;
      loss += g.loss;
      for (size_t k = 0; k < 3; ++k) groups[k] += g.group_mean[k];
      points += g.points;
      for (auto& [key, r] : g.grads) {
        auto [it, fresh] = grads.try_emplace(key, std::move(r));
        if (!fresh) it->second += r;  // try_emplace moved nothing: the key was there
      }
    }
    const auto t1 = Clock::now();
    const double lr = schedule_.at(s);
    if (used == 0 || !diverged_.empty()) return {s, std::nan(""), lr, std::nan(""), seconds_since(t0), points};
    for (auto& [key, r] : grads) r /= float(used);
    const double norm = rt::clip_grad_norm(grads, o_.clip > 0 ? o_.clip : INFINITY);  // an infinite bound never scales
    if (!std::isfinite(norm)) {
      diverged_ = "the gradient's norm is " + number(norm);
      return {s, std::nan(""), lr, norm, seconds_since(t0), points};
    }
    rt::ParamMap<float> params = net_.parameters();
    rt::ParamSet<float> set = as_param_set(params);
    adam_.step(set, grads, lr);
    copy_into(set, params);
    net_.set_parameters(params);
    sum.optimizer_s += seconds_since(t1);
    for (double& m : groups) m /= double(used);
    return {s, loss / double(used), lr, norm, seconds_since(t0), points, groups};
  }

  // The AV2 metrics of the current weights on the validation logs, through the inference path itself
  // (the exported weights folded into a graph, run by the CPU executor) and the project's own scoring.
  eval::Report validate() const { return score_weights(o_.config, net_.export_weights(), val_); }

  core::TensorMap weights() const { return net_.export_weights(); }
  bool has_validation() const { return !val_.empty(); }

  // Why the run cannot go on after the last step, or "": a sample's loss or gradient, or the step's gradient
  // norm, not finite; or a tensor (a weight, a BatchNorm statistic) the weights loader would refuse, found by
  // the loader's own check, so that no checkpoint and no output holds one.
  std::string divergence() const {
    if (!diverged_.empty()) return diverged_;
    const std::string bad = model::implausible_value(net_.export_weights());
    return bad.empty() ? "" : bad + ", which the weights loader refuses";
  }

 private:
  const TrainRun& o_;
  rt::TrainableFlow4D<float> net_;
  rt::Adam<float> adam_;
  rt::LrSchedule schedule_;
  std::vector<LogFrames> train_, val_;
  SampleOrder order_;
  std::string diverged_;  // what the last step found not finite
};

// Adam moves every weight by about the learning rate each step, whatever the gradient's scale, and Flow4D's
// weights are of order 0.1: a rate above 1 can only blow the weights up, so it is refused before any work
// rather than found out steps later.
constexpr double kLargestLr = 1;
const double kDefaultLr = flow4d::TrainOptions().lr;

void check_rates(const TrainRun& o) {
  if (!std::isfinite(o.lr) || !(o.lr > 0) || o.lr > kLargestLr)
    throw Error("train: --lr " + number(o.lr) + " is not a usable learning rate: it must be above 0 and at most " +
                number(kLargestLr) + " (the default is " + number(kDefaultLr) + ")");
  if (!(o.lr_min >= 0) || o.lr_min > o.lr)
    throw Error("train: --lr-min " + number(o.lr_min) + " must be 0 .. --lr (" + number(o.lr) + ")");
  if (!(o.clip >= 0) || !std::isfinite(o.clip))
    throw Error("train: --clip " + number(o.clip) + " must be 0 (no clipping) or a positive, finite norm");
}

void check_options(const TrainRun& o) {
  if (o.train_logs.empty()) throw Error("train: no training logs (--train)");
  if (o.steps < 1) throw Error("train: --steps must be at least 1");
  if (o.batch < 1 || o.batch > 1024) throw Error("train: --batch must be 1 .. 1024");
  check_rates(o);
  if (o.warmup < 0 || (o.warmup > 0 && o.warmup >= o.steps)) throw Error("train: --warmup must be 0 .. --steps - 1");
  if (o.val_every < 0 || o.checkpoint_every < 0 || o.log_every < 0)
    throw Error("train: --val-every, --checkpoint-every and --log-every must be 0 or more steps");
  if (!(o.voxel_size >= 0) || !std::isfinite(o.voxel_size))
    throw Error("train: --voxel-size must be a positive number of metres");
  if (o.out.empty()) throw Error("train: --out is required");
  // What the run reads is never written over, --force or not; no two outputs are one file.
  io::Inputs inputs(o.train_logs);
  inputs.add(o.val_logs);
  inputs.add(o.init);
  // A resumed run goes on with its own record: the CSV and PNG beside its checkpoint are its own.
  const bool own_record = o.force || std::filesystem::exists(o.checkpoint);
  io::check_output_path(o.out, o.force, inputs);
  io::check_output_path(o.csv, own_record, inputs);
  io::check_output_path(o.out + ".png", own_record, inputs);
  io::check_output_path(o.checkpoint, true, inputs);  // an existing checkpoint is resumed
  io::check_distinct_outputs({o.out, o.csv, o.out + ".png", o.checkpoint});
}

// The error that ends a diverged run at step s (0-based; said 1-based, as the progress lines count), with
// `saved` the step of the checkpoint on disk (0: none). Nothing more is written: the loader would refuse the
// weights, and the checkpoint is the last state that was still good.
Error diverged(const TrainRun& o, int64_t s, const std::string& why, int64_t saved) {
  std::string m = "train: the run diverged at step " + std::to_string(s + 1) + "/" + std::to_string(o.steps) + ": " +
                  why + ". Lower --lr (" + number(o.lr) + " here; the default is " + number(kDefaultLr) +
                  ") and run again. '" + o.out + "' was not written";
  if (saved == 0) return Error(m + ", nor a checkpoint");
  return Error(m + "; the checkpoint '" + o.checkpoint + "' of step " + std::to_string(saved) +
               " is kept as it was. A checkpoint resumes only with the options it was written with: to go on from "
               "its weights at another --lr, write them with `flow4d train --export " +
               o.checkpoint + " --out W` and start from --init W");
}

// What the weights loader would refuse in weights about to be written, as the file will hold them, or "".
// --half rounds to float16, whose largest value is 65504: a weight the float32 check passes may be infinite there.
std::string unloadable(const core::TensorMap& weights, bool half) {
  if (const std::string bad = model::implausible_value(weights); !bad.empty())
    return bad + ", which the weights loader refuses";
  if (!half) return "";
  core::TensorMap rounded = weights;
  for (auto& [key, t] : rounded)
    for (float& v : t.data) v = core::half_to_float(core::half_bits(v));
  const std::string bad = model::implausible_value(rounded);
  return bad.empty() ? ""
                     : "rounded to float16 (--half, largest 65504), " + bad +
                           ", which the weights loader refuses: write them without --half";
}

// What a trained file says of itself: the model, and train.* = the run's description and the steps done.
std::map<std::string, std::string> trained_metadata(const model::ModelConfig& config,
                                                    const std::map<std::string, std::string>& run, int64_t steps) {
  std::map<std::string, std::string> meta = model::metadata_for(config, "flow4d train");
  for (const auto& [k, v] : run) meta["train." + k] = v;
  meta["train.steps"] = std::to_string(steps);
  return meta;
}

}  // namespace

eval::Report score_weights(const model::ModelConfig& config, const core::TensorMap& weights,
                           const std::vector<LogFrames>& logs) {
  const model::ModelGraph graph = model::build_graph(config, weights);
  eval::Report report;
  for (const LogFrames& log : logs)
    for (size_t t = 0; t < targets_of(log); ++t) {
      const io::FrameData& f = log.frames[t];
      if (f.flow_is_valid.empty() || f.flow_category_indices.empty()) continue;  // as eval: not scored
      const TrainSample s = make_sample(log, t, config, Augmentation::none());
      const model::ModelOutput out = cpu::run_flow4d_cpu(graph, s.input);
      const model::SceneFlow flow = model::compose_flow(log.frames[t].lidar, s.input, out);
      eval::score_frame(log.frames[t], log.frames[t + 1], flow.flow, report);
    }
  if (report.frames == 0) throw Error("train: no frame of the validation logs has flow labels and categories to score");
  report.finish();
  return report;
}

TrainRun plan_run(const flow4d::TrainOptions& p) {
  if (p.frames < 2 || p.frames > 5) throw Error("train: frames must be 2 .. 5, not " + std::to_string(p.frames));
  if (p.augment != "full" && p.augment != "mirror" && p.augment != "none")
    throw Error("train: augment must be full, mirror or none, not '" + p.augment + "'");
  if (p.loss != "deflow" && p.loss != "deflow-relative")
    throw Error("train: loss must be deflow or deflow-relative, not '" + p.loss + "'");
  check_model_name(p.model);
  TrainRun o;
  static_cast<flow4d::TrainOptions&>(o) = p;
  o.train_logs = io::expand_log_paths(p.train_logs, "train: training log");
  o.val_logs = io::expand_log_paths(p.val_logs, "train: validation log");
  o.config.voxels.frames = p.frames;
  o.mirror = p.augment != "none";
  o.rotate = p.augment == "full";
  o.weighting = p.loss == "deflow-relative" ? train::DeflowWeighting::relative : train::DeflowWeighting::metres;
  return o;
}

TrainSummary run_training(const TrainRun& options, const Progress& progress) {
  TrainRun o = options;
  if (o.checkpoint.empty()) o.checkpoint = o.out + ".ckpt";
  if (o.csv.empty()) o.csv = o.out + ".csv";
  check_options(o);
  const core::TensorMap initial = initial_weights(o);  // settles the model first
  Trainer trainer(o, initial);
  TrainSummary sum;
  RunLog csv(o.csv, o.out + ".png", o.weighting == train::DeflowWeighting::relative ? "DEFLOW-RELATIVE" : "DEFLOW");
  if (std::filesystem::exists(o.checkpoint)) {
    const Checkpoint c = load_checkpoint(o.checkpoint);
    if (c.run != run_description(o) || c.config.voxels != o.config.voxels ||  // the grid and frame count
        !same_model(c.config, o.config))
      throw Error("train: checkpoint '" + o.checkpoint +
                  "' belongs to a run with other data, seed or model; remove it to start over");
    if (c.step > o.steps)
      throw Error("train: checkpoint '" + o.checkpoint + "' is at step " + std::to_string(c.step) + ", past --steps " +
                  std::to_string(o.steps));
    if (const std::string bad = unloadable(c.weights, false); !bad.empty())
      throw Error("train: checkpoint '" + o.checkpoint + "': " + bad + ": remove it to start over");
    trainer.restore(c);
    sum.first_step = c.step;
    csv.resume(c.step);
  }
  const auto t0 = Clock::now();
  int64_t saved = sum.first_step;  // the step of the checkpoint on disk
  for (int64_t s = sum.first_step; s < o.steps; ++s) {
    const StepRecord r = trainer.step(s, sum);
    sum.records.push_back(r);
    csv.add(r);
    if (const std::string why = trainer.divergence(); !why.empty()) {
      csv.write();  // the record up to the step that diverged, to see it coming
      throw diverged(o, s, why, saved);
    }
    if (progress) progress(r, o.steps);
    const bool last = s + 1 == o.steps;
    if (trainer.has_validation() && ((o.val_every > 0 && (s + 1) % o.val_every == 0) || last))
      csv.add(s + 1, trainer.validate());
    const bool checkpoint = last || (o.checkpoint_every > 0 && (s + 1) % o.checkpoint_every == 0);
    // The record first: a kill between the two leaves one that reaches past the checkpoint, never short of it.
    if (checkpoint || (o.log_every > 0 && (s + 1) % o.log_every == 0)) csv.write();
    if (checkpoint) {
      save_checkpoint(o.checkpoint, trainer.snapshot(s + 1));
      saved = s + 1;
    }
  }
  sum.steps = o.steps;
  sum.seconds = seconds_since(t0);
  if (const std::string bad = unloadable(trainer.weights(), o.half); !bad.empty())
    throw Error("train: the trained weights: " + bad + "; '" + o.out + "' was not written");
  io::write_safetensors(o.out, trainer.weights(), trained_metadata(o.config, run_description(o), o.steps), o.force,
                        o.half);  // without --force, a file that appeared meanwhile is not replaced
  return sum;
}

void export_checkpoint(const std::string& checkpoint, const std::string& out, bool half, bool force) {
  io::check_output_path(out, force, {checkpoint});
  const Checkpoint c = load_checkpoint(checkpoint);
  if (const std::string bad = unloadable(c.weights, half); !bad.empty())
    throw Error("train: checkpoint '" + checkpoint + "': " + bad + "; '" + out + "' was not written");
  io::write_safetensors(out, c.weights, trained_metadata(c.config, c.run, c.step), force, half);
}

}  // namespace flow4d::train
