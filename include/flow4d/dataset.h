#pragma once
// A whole dataset, split over processes that never talk to each other: every OpenSceneFlow .h5 log of a
// directory, sorted by name; shard i of n takes the logs whose position in that order is i modulo n. Each
// log's flow goes to OUT_DIR/<log name>_flow4d.h5, written under a temporary name and renamed when the
// log is complete, so a finished output is never half-written and a run killed at any moment resumes by
// skipping the outputs that exist (and removing what the killed run left of the log it was writing; do not
// run the same shard twice at once). Part of flow4d::tools.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "flow4d/engine.h"
#include "flow4d/export.h"

namespace flow4d {

struct FLOW4D_API DatasetOptions {
  std::string dir;      // holds the .h5 logs
  std::string out_dir;  // created if missing; never one of the inputs
  uint32_t shard = 0, shards = 1;
  bool force = false;  // recompute outputs that exist
};
// "i/n" with 0 <= i < n; throws flow4d::Error otherwise.
FLOW4D_API void parse_shard(const std::string& text, uint32_t& shard, uint32_t& shards);

struct FLOW4D_API DatasetSummary {
  size_t logs = 0;  // in the whole dataset
  size_t in_shard = 0, done = 0, skipped = 0;
  size_t frames = 0;                  // predicted by this run
  std::vector<std::string> failures;  // "log: message"
  double seconds = 0;
};

// The logs of `dir` this shard owns, in order.
FLOW4D_API std::vector<std::string> shard_logs(const DatasetOptions& options, size_t* total = nullptr);
FLOW4D_API std::string dataset_output(const DatasetOptions& options, const std::string& log);

// Told when a log starts ("run"), is skipped ("skip"), finishes ("done") or fails ("fail: message").
using DatasetProgress = std::function<void(const std::string& log, const std::string& what)>;

// A log that fails is reported and left without output; the others go on.
FLOW4D_API DatasetSummary predict_dataset(Engine& engine, const DatasetOptions& options,
                                          const DatasetProgress& progress = {});

}  // namespace flow4d
