// `flow4d submit`: predictions -> an Argoverse 2 Scene Flow Challenge submission zip (flow4d/submission.h).
#include <cstdio>

#include "commands.h"
#include "flow4d/submission.h"

namespace flow4d::cli {

Action add_submit_command(CLI::App& app, const GlobalOptions&) {
  auto* sub = app.add_subcommand(
      "submit", "Argoverse 2 Scene Flow Challenge submission (feather files, zipped) from predictions");
  static SubmissionOptions o;
  sub->add_option("--logs", o.logs, "the split's .h5 logs, or directories of them (evaluated sweeps carry eval_mask)")
      ->required();
  sub->add_option("--predictions", o.predictions,
                  "a directory of <log id>_flow4d.h5 files (infer --dataset writes them), or one file for one log")
      ->required();
  sub->add_option("--result", o.result,
                  "the predictions are logs with in-log results (infer --into-log NAME): this NAME");
  sub->add_option("--version", o.version,
                  "leaderboard version: 1 (2023, Three-way EPE) or 2 (2024, Bucketed Normalized EPE)")
      ->check(CLI::IsMember({1, 2}))
      ->capture_default_str();
  sub->add_option("--out", o.out, "the submission .zip")->required();
  sub->add_flag("--force", o.force, "replace an existing --out");
  return [] {
    const SubmissionSummary s = write_submission(o);
    std::printf("submit: leaderboard version %d: %zu log(s), %zu sweep(s), %llu row(s) -> %s (%.1f MiB)\n", o.version,
                s.logs, s.sweeps, static_cast<unsigned long long>(s.rows), o.out.c_str(), double(s.bytes) / (1 << 20));
    return 0;
  };
}

}  // namespace flow4d::cli
