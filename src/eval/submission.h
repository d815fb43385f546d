#pragma once
// Argoverse 2 Scene Flow Challenge submissions, in the layout OpenSceneFlow's write_output_file produces:
// one folder per log id, one <timestamp_ns>.feather per evaluated sweep (the frames that carry an
// eval_mask), zipped. The feather files are written by the Apache Arrow JavaScript library
// (tools/arrow/write_feather.mjs, run with Node.js); flow4d rounds to float16 itself.
//   version 1 (2023, Three-way EPE): flow_tx_m, flow_ty_m, flow_tz_m (float16, the full flow) and
//     is_dynamic (bool), one row per point of the eval_mask, in point order, ground points included
//     (with the flow the prediction gives them: the ego motion);
//   version 2 (2024, Bucketed Normalized EPE): is_valid (bool, all true), flow_tx_m, flow_ty_m, flow_tz_m
//     (float16, the flow minus the ego-motion flow), one row per point of the sweep.
#include <cstdint>
#include <string>
#include <vector>

#include "flow4d/submission.h"

namespace flow4d::eval {

// The public options and summary (flow4d/submission.h); the directories among `logs` expanded already, and
// empty arrow_dir / node meaning the installed Arrow tools and node on PATH.
using flow4d::SubmissionOptions;
using flow4d::SubmissionSummary;

// Throws flow4d::Error, leaving no archive behind, on a missing or mismatched prediction, non-finite flow,
// a log without eval_mask, an existing `out` without `force`, or a missing Node.js / Arrow library.
SubmissionSummary write_submission(const SubmissionOptions& options);

// The Arrow tools directory: the source tree's tools/arrow, else the installed share/flow4d/arrow
// (FLOW4D_ARROW_DIR, read by the callers at the API edge, goes in SubmissionOptions::arrow_dir).
std::string default_arrow_dir();

}  // namespace flow4d::eval
