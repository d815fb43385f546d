#include "eval/submission.h"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>

#include <nlohmann/json.hpp>

#include "eval/evaluate_log.h"
#include "flow4d/error.h"
#include "flow4d/interrupt.h"
#include "formats/h5log.h"
#include "core/half.h"
#include "io/output_path.h"
#include "formats/zip.h"

namespace flow4d::eval {

namespace fs = std::filesystem;

namespace {

// A log's id (its file name without .h5) names a folder of the archive: it must stay one plain name.
std::string log_id(const std::string& log_path) {
  const std::string id = fs::path(log_path).stem().string();
  io::check_path_component(id, "log '" + log_path + "': its id");
  if (id[0] == '.') throw Error("log '" + log_path + "': its id '" + id + "' starts with a '.' (a hidden folder)");
  return id;
}

// Every file the submission reads: the logs, the prediction file or directory, the feather script.
io::Inputs inputs_of(const SubmissionOptions& o, const std::string& arrow) {
  io::Inputs inputs(o.logs);
  inputs.add(o.predictions);
  inputs.add(arrow);
  return inputs;
}

std::string prediction_for(const std::string& log, const SubmissionOptions& o) {
  if (!fs::is_directory(o.predictions)) {
    if (o.logs.size() != 1)
      throw Error("--predictions '" + o.predictions + "' is one file, but " + std::to_string(o.logs.size()) +
                  " logs were given: give a directory");
    return o.predictions;
  }
  const std::string id = fs::path(log).stem().string();
  for (const std::string& name : {id + "_flow4d.h5", id + ".h5"}) {
    const fs::path p = fs::path(o.predictions) / name;
    if (fs::exists(p) && !fs::equivalent(p, log)) return p.string();
  }
  throw Error("no prediction for log '" + id + "' in '" + o.predictions + "' (looked for " + id + "_flow4d.h5 and " +
              id + ".h5)");
}

// Rows of one sweep as the feather writer reads them: 3 half-precision bit patterns per row, then (version
// 1) one is_dynamic byte per row.
std::string sweep_columns(const io::FrameData& frame, const io::FrameData& next, const io::FlowFrame& pred, int version,
                          const std::string& where, uint64_t* rows) {
  const size_t n = frame.points();
  if (pred.flow.size() != 3 * n)
    throw Error(where + ": the prediction has " + std::to_string(pred.flow.size() / 3) + " rows, the sweep " +
                std::to_string(n));
  if (frame.eval_mask.size() != n) throw Error(where + ": eval_mask has the wrong length");
  std::vector<float> flow;
  std::vector<uint8_t> dynamic;
  const std::vector<float> ego = pose_flow(frame, next);
  if (version == 1) {
    std::vector<uint8_t> is_dynamic = pred.is_dynamic;
    if (is_dynamic.empty())  // in-log results carry none: the model's rule, |flow - ego motion| >= 0.05 m
      for (size_t i = 0; i < n; ++i)
        is_dynamic.push_back(std::hypot(pred.flow[3 * i] - ego[3 * i], pred.flow[3 * i + 1] - ego[3 * i + 1],
                                        pred.flow[3 * i + 2] - ego[3 * i + 2]) >= 0.05f);
    if (is_dynamic.size() != n) throw Error(where + ": is_dynamic has the wrong length");
    for (size_t i = 0; i < n; ++i)
      if (frame.eval_mask[i]) {
        flow.insert(flow.end(), pred.flow.begin() + 3 * i, pred.flow.begin() + 3 * i + 3);
        dynamic.push_back(is_dynamic[i] ? 1 : 0);
      }
  } else {  // version 2 scores the flow relative to the ego motion
    flow.resize(3 * n);
    for (size_t k = 0; k < 3 * n; ++k) flow[k] = pred.flow[k] - ego[k];
  }
  std::string bytes(flow.size() * 2, '\0');
  size_t bad = 0;
  for (size_t k = 0; k < flow.size(); ++k) {
    const uint16_t h = core::half_bits(flow[k]);
    bad += (h & 0x7c00u) == 0x7c00u;  // NaN, infinite, or beyond float16's 65504
    bytes[2 * k] = char(h & 0xff);
    bytes[2 * k + 1] = char(h >> 8);
  }
  if (bad)
    throw Error(where + ": " + std::to_string(bad) +
                " flow value(s) non-finite or beyond float16's range; the server "
                "would score them, so nothing is written");
  bytes.append(dynamic.begin(), dynamic.end());
  *rows = flow.size() / 3;
  return bytes;
}

void run_node(const std::string& node_program, const std::string& script, const std::string& manifest) {
  const char* node = node_program.empty() ? "node" : node_program.c_str();
  const pid_t pid = ::fork();
  if (pid < 0) throw Error("cannot start Node.js: fork failed");
  if (pid == 0) {
    ::execlp(node, node, script.c_str(), manifest.c_str(), static_cast<char*>(nullptr));
    std::fprintf(stderr, "flow4d: cannot run '%s': install Node.js (Debian: apt-get install nodejs npm)\n", node);
    ::_exit(127);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw Error("writing the feather files with Node.js failed (" + std::string(node) + " " + script + "); see above");
}

void check_arrow(const std::string& dir) {
  if (!fs::exists(fs::path(dir) / "write_feather.mjs"))
    throw Error("the Arrow tools are not in '" + dir + "' (write_feather.mjs missing); set FLOW4D_ARROW_DIR");
  if (!fs::exists(fs::path(dir) / "node_modules" / "apache-arrow" / "package.json"))
    throw Error("the Apache Arrow JavaScript library is not installed in '" + dir + "': run npm ci --prefix " + dir +
                " (scripts/install-deps.sh does)");
}

}  // namespace

std::string default_arrow_dir() {
  if (fs::exists(fs::path(FLOW4D_ARROW_SOURCE_DIR) / "write_feather.mjs")) return FLOW4D_ARROW_SOURCE_DIR;
  return FLOW4D_ARROW_INSTALL_DIR;
}

SubmissionSummary write_submission(const SubmissionOptions& o) {
  if (o.version != 1 && o.version != 2)
    throw Error("leaderboard version must be 1 or 2, not " + std::to_string(o.version));
  if (o.logs.empty()) throw Error("no logs given");
  const std::string arrow = o.arrow_dir.empty() ? default_arrow_dir() : o.arrow_dir;
  io::check_output_path(o.out, o.force, inputs_of(o, arrow));
  std::vector<std::string> ids;  // every name checked before any work
  for (const std::string& log_path : o.logs) {
    ids.push_back(log_id(log_path));
    if (std::count(ids.begin(), ids.end(), ids.back()) > 1) throw Error("two logs have the id '" + ids.back() + "'");
  }
  check_arrow(arrow);
  const io::TempDir staging(o.out);  // the raw columns and feather files; removed however we leave
  const fs::path staging_dir = staging.path();
  nlohmann::json manifest = {{"files", nlohmann::json::array()}};
  std::vector<io::ZipEntry> entries;
  SubmissionSummary summary;
  for (size_t l = 0; l < o.logs.size(); ++l) {
    const std::string &log_path = o.logs[l], &id = ids[l];
    const std::string pred_path = prediction_for(log_path, o);
    io::LogReader log(log_path), pred(pred_path);
    const std::set<std::string> predicted(pred.frames().begin(), pred.frames().end());
    fs::create_directories(staging_dir / id);
    size_t log_sweeps = 0;
    for (size_t i = 0; i < log.frames().size(); ++i) {
      // Most sweeps of a test log are not evaluated: look for the mask before reading the frame.
      if (!io::has_dataset(log_path, log.frames()[i], "eval_mask")) continue;
      const io::FrameData frame = log.read(i, true);
      if (frame.eval_mask.empty()) continue;
      const std::string where = "log " + id + " sweep " + frame.timestamp;
      throw_if_stop_requested();
      io::check_path_component(frame.timestamp, where + ": the frame name");
      if (i + 1 >= log.frames().size()) throw Error(where + ": an evaluated sweep without a successor");
      if (!predicted.count(frame.timestamp)) throw Error(where + ": missing from the prediction '" + pred_path + "'");
      uint64_t rows = 0;
      const std::string bytes = sweep_columns(
          frame, log.read(i + 1), io::read_flow(pred_path, frame.timestamp, o.result), o.version, where, &rows);
      const fs::path raw = staging_dir / id / (frame.timestamp + ".bin"),
                     feather = staging_dir / id / (frame.timestamp + ".feather");
      io::write_file_atomically(raw.string(), bytes, io::Existing::refuse);
      manifest["files"].push_back(
          {{"out", feather.string()}, {"rows", rows}, {"version", o.version}, {"data", raw.string()}});
      entries.push_back({id + "/" + frame.timestamp + ".feather", feather.string()});
      summary.rows += rows;
      ++log_sweeps;
    }
    if (log_sweeps == 0) throw Error("log '" + log_path + "' has no eval_mask on any sweep: not a test split");
    summary.sweeps += log_sweeps;
    ++summary.logs;
  }
  const fs::path manifest_path = staging_dir / "manifest.json";
  io::write_file_atomically(manifest_path.string(), manifest.dump(), io::Existing::refuse);
  run_node(o.node, (fs::path(arrow) / "write_feather.mjs").string(), manifest_path.string());
  summary.bytes = io::write_zip(o.out, entries, io::existing_for(o.force));
  return summary;
}

}  // namespace flow4d::eval
