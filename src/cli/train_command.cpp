// `flow4d train`: Flow4D or DeltaFlow trained on the CPU on logs with ground-truth flow, through
// flow4d::train_model.
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>

#include "commands.h"
#include "flow4d/error.h"
#include "flow4d/train.h"

namespace flow4d::cli {

namespace {

// Where a person watches (a terminal) the bar is redrawn in place every step. Elsewhere (the log file of a
// batch job) a line is written every `every` steps and at the end, with the loss and its three speed groups
// averaged over those steps: one sample's loss is too noisy to read, and a redrawn bar is one endless line.
class TrainProgress {
 public:
  explicit TrainProgress(int64_t every) : terminal_(isatty(2)), every_(every) {}
  void operator()(const TrainStep& r, int64_t total) {
    seconds_ += r.seconds;
    ++done_, ++averaged_;
    loss_sum_ += r.loss;
    for (size_t k = 0; k < 3; ++k) group_sum_[k] += r.group_mean[k];
    const bool last = r.step + 1 == total;
    if (terminal_) return draw_bar(r, total, last);
    if (last || (every_ > 0 && (r.step + 1) % every_ == 0)) write_line(r, total);
  }

 private:
  double rate() const { return seconds_ > 0 ? double(done_) / seconds_ : 0; }
  double seconds_left(const TrainStep& r, int64_t total) const {
    return rate() > 0 ? double(total - r.step - 1) / rate() : 0;
  }
  void draw_bar(const TrainStep& r, int64_t total, bool last) const {
    const int width = 30, filled = int(width * double(r.step + 1) / double(total));
    std::fprintf(stderr, "\r[%-*s] step %lld/%lld  loss %.4f  %.2f steps/s  %.0f s left   ", width,
                 std::string(size_t(filled), '#').c_str(), (long long)(r.step + 1), (long long)total, r.loss, rate(),
                 seconds_left(r, total));
    if (last) std::fprintf(stderr, "\n");
  }
  void write_line(const TrainStep& r, int64_t total) {
    const double n = double(averaged_);
    std::fprintf(stderr,
                 "step %lld/%lld  loss %.4f (slow %.4f, mid %.4f, fast %.4f; mean over steps %lld-%lld)  %.2f steps/s  "
                 "%.0f s left\n",
                 (long long)(r.step + 1), (long long)total, loss_sum_ / n, group_sum_[0] / n, group_sum_[1] / n,
                 group_sum_[2] / n, (long long)(r.step + 2 - averaged_), (long long)(r.step + 1), rate(),
                 seconds_left(r, total));
    std::fflush(stderr);
    averaged_ = 0;
    loss_sum_ = 0;
    group_sum_ = {};
  }

  bool terminal_;
  int64_t every_;
  double seconds_ = 0, loss_sum_ = 0;
  std::array<double, 3> group_sum_{};
  int64_t done_ = 0, averaged_ = 0;
};

}  // namespace

Action add_train_command(CLI::App& app, const GlobalOptions&) {
  auto* sub = app.add_subcommand(
      "train", "Train Flow4D or DeltaFlow on the CPU (DeFlow loss, Adam) on logs with ground-truth flow");
  static TrainOptions o;
  static bool no_augment = false;
  sub->add_option("--train", o.train_logs,
                  "training logs (.h5 with flow), or directories of them (required unless --export)");
  sub->add_option("--val", o.val_logs, "validation logs or directories: AV2 metrics in the CSV");
  sub->add_option("--frames", o.frames, "frames the model reads (2 .. 5)")
      ->check(CLI::Range(2, 5))
      ->capture_default_str();
  sub->add_option("--steps", o.steps, "optimizer steps")->capture_default_str();
  sub->add_option("--batch", o.batch,
                  "samples per step: their gradients are averaged (each sample's BatchNorms use its own statistics)")
      ->capture_default_str();
  sub->add_option("--lr", o.lr, "Adam learning rate")->capture_default_str();
  sub->add_flag("--cosine", o.cosine, "cosine learning-rate schedule down to --lr-min");
  sub->add_option("--lr-min", o.lr_min, "--cosine: the final learning rate")->capture_default_str();
  sub->add_option("--warmup", o.warmup, "linear warm-up steps (either schedule)")->capture_default_str();
  sub->add_option("--clip", o.clip, "clip the gradients' global norm to this (0: no clipping)")->capture_default_str();
  sub->add_option("--augment", o.augment,
                  "full: a random rotation about z and a mirror (y -> -y) half the time, as Flow4D's authors train; "
                  "mirror: the mirror alone, so roads keep their direction but traffic drives on either side; none")
      ->check(CLI::IsMember({"full", "mirror", "none"}))
      ->capture_default_str();
  sub->add_flag("--no-augment", no_augment, "the same as --augment none")->excludes("--augment");
  sub->add_flag("--reverse-time", o.reverse_time,
                "read half the samples backwards in time (pc0 = t + 1, pc1 = t, history t + 2 ...), with exact "
                "backward labels from each body's rigid motion, so only the order of the sweeps tells the direction "
                "of motion; the logs need instance ids (flow_instance_id), as flow4d synth writes them");
  sub->add_option("--loss", o.loss,
                  "deflow: the DeFlow loss as published (errors in metres); deflow-relative: a point faster than 1 m/s "
                  "counts its error times 1 m/s / its speed, as the bucketed metric normalizes by speed")
      ->check(CLI::IsMember({"deflow", "deflow-relative"}))
      ->capture_default_str();
  sub->add_option("--seed", o.seed, "seed of the initial weights, the data order and the augmentation")
      ->capture_default_str();
  sub->add_option("--init", o.init, "start from these weights (safetensors) instead of seeded random ones");
  sub->add_option("--val-every", o.val_every, "steps between validations (0: at the end)")->capture_default_str();
  sub->add_option("--checkpoint-every", o.checkpoint_every, "steps between checkpoints")->capture_default_str();
  sub->add_option(
         "--log-every", o.log_every,
         "steps between rewrites of the CSV and the PNG of the learning curves, and between progress lines where "
         "stderr is not a terminal (0: at checkpoints, and one line at the end)")
      ->capture_default_str();
  sub->add_option("--out", o.out, "the trained weights (safetensors; infer --weights takes them)")->required();
  sub->add_option("--checkpoint", o.checkpoint, "the run's checkpoint (default: OUT.ckpt); an existing one is resumed");
  sub->add_option("--csv", o.csv, "per-step loss and validation metrics (default: OUT.csv)");
  sub->add_flag("--force", o.force, "replace an existing --out file");
  sub->add_option("--model", o.model,
                  "model of a fresh run: flow4d (default) or deltaflow; with --init, the weights' own")
      ->check(CLI::IsMember({"flow4d", "deltaflow"}));
  sub->add_option("--block", o.block,
                  "Flow4D's block type: STDB-P (the released model; default), STDB-B, STDB-D or Conv4D (the paper's "
                  "ablation); with --init, the weights' own");
  sub->add_option("--planes", o.planes,
                  "DeltaFlow's 10 widths, the first and last 16 (default 16,32,64,128,256,256,128,64,32,16); with "
                  "--init, the weights' own")
      ->delimiter(',');
  sub->add_option("--num-layer", o.num_layer,
                  "DeltaFlow's residual blocks per stage, 9 numbers (default 2 each, MinkUNet18; 1 each is the "
                  "smallest); with --init, the weights' own")
      ->delimiter(',');
  sub->add_option("--voxel-size", o.voxel_size,
                  "voxel edge in metres over the same range (default: --init's, or the released model's 0.2); "
                  "weights trained on another one are trained on this one");
  sub->add_flag("--half", o.half, "write --out as float16 (half the size; the loader widens it back to float32)");
  static std::string export_from;
  sub->add_option("--export", export_from,
                  "write --out from this checkpoint's weights and stop (a run stopped early, or one still going); "
                  "--train is then not needed");
  return [] {
    if (!export_from.empty()) {
      export_checkpoint(export_from, o.out, o.half, o.force);
      std::printf("train: the weights of %s -> %s\n", export_from.c_str(), o.out.c_str());
      return 0;
    }
    if (o.train_logs.empty()) throw Error("train: --train is required (training logs or directories)");
    if (no_augment) o.augment = "none";
    const TrainResult s = train_model(o, TrainProgress(o.log_every));
    const int64_t done = s.steps - s.first_step;
    std::printf(
        "train: %lld step(s) in %.1f s (%.2f steps/s; forward %.0f%%, backward %.0f%%, optimizer %.0f%%) -> %s\n",
        (long long)done, s.seconds, done > 0 ? done / s.seconds : 0.0,
        100 * s.forward_seconds / std::max(1e-9, s.seconds), 100 * s.backward_seconds / std::max(1e-9, s.seconds),
        100 * s.optimizer_seconds / std::max(1e-9, s.seconds), o.out.c_str());
    return 0;
  };
}

}  // namespace flow4d::cli
