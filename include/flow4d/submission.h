#pragma once
// Argoverse 2 Scene Flow Challenge submissions in the layout OpenSceneFlow writes: one folder per log id,
// one <timestamp_ns>.feather per evaluated sweep, zipped (docs/metrics.md, "Challenge submissions").
// `flow4d submit` is this call. Part of flow4d::tools.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>
#include "flow4d/export.h"

namespace flow4d {

struct FLOW4D_API SubmissionOptions {
  std::vector<std::string> logs;  // the split's .h5 logs, or directories of them (evaluated sweeps carry eval_mask)
  // A prediction file (one log), or a directory holding <log id>_flow4d.h5 or <log id>.h5 per log.
  std::string predictions;
  std::string result;     // the predictions are logs with in-log results: this dataset name
  int version = 2;        // leaderboard version: 1 (2023, Three-way EPE) or 2 (2024, bucketed)
  std::string out;        // the .zip
  bool force = false;     // replace an existing `out`
  std::string arrow_dir;  // the Arrow tools (write_feather.mjs); empty: FLOW4D_ARROW_DIR, else the installed ones
  std::string node;       // the Node.js program; empty: FLOW4D_NODE, else node on PATH
};

struct FLOW4D_API SubmissionSummary {
  size_t logs = 0, sweeps = 0;
  uint64_t rows = 0, bytes = 0;
};

// Throws flow4d::Error, leaving no archive behind, on a missing or mismatched prediction, non-finite flow,
// a log without eval_mask, an existing `out` without `force`, or a missing Node.js / Arrow library.
FLOW4D_API SubmissionSummary write_submission(const SubmissionOptions& options);

}  // namespace flow4d
