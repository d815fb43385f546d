// `flow4d eval`: predicted flow scored against logs' ground truth (flow4d/metrics.h: evaluate_split).
#include <cstdio>

#include "commands.h"
#include "flow4d/metrics.h"

namespace flow4d::cli {

Action add_eval_command(CLI::App& app, const GlobalOptions&) {
  auto* sub = app.add_subcommand("eval", "Score predicted flow against logs' ground truth (AV2 metrics)");
  static std::vector<std::string> preds, gts;
  static std::string json, result;
  static bool force = false, directions = false;
  sub->add_option("--pred", preds,
                  "flow file(s) written by flow4d infer (or logs holding in-log results: --result), one per --gt log; "
                  "with --gt DIR, the --out-dir of infer --dataset")
      ->required();
  sub->add_option("--result", result,
                  "--pred is a log: the flow is its dataset of this name in each frame (infer --into-log)");
  sub->add_option("--gt", gts,
                  "OpenSceneFlow log(s) with ground truth, or a directory of them; several are scored as "
                  "one split (frame means over all their frames)")
      ->required();
  sub->add_option("--json", json, "also write the metrics (and every bucket) as JSON");
  sub->add_flag("--force", force, "replace an existing --json file");
  sub->add_flag("--directions", directions,
                "also print, per class, the predicted motion's length and direction against the true motion's");
  return [] {
    const MetricsReport r = evaluate_split({preds, gts, result, json, force});
    if (r.logs > 1) std::printf("%zu logs\n", r.logs);
    std::printf("%s", r.table.c_str());
    if (directions) std::printf("%s", r.directions.c_str());
    return 0;
  };
}

}  // namespace flow4d::cli
