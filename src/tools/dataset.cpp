// predict_dataset(): one shard of a directory of logs, resumable.
#include "flow4d/dataset.h"

#include <algorithm>
#include <chrono>
#include <filesystem>

#include "flow4d/error.h"
#include "flow4d/interrupt.h"
#include "flow4d/log.h"
#include "flow4d/opensceneflow.h"
#include "formats/h5log.h"

namespace flow4d {

namespace fs = std::filesystem;

void parse_shard(const std::string& text, uint32_t& shard, uint32_t& shards) {
  const size_t slash = text.find('/');
  auto num = [&](const std::string& s) -> uint64_t {
    if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string::npos)
      throw Error("--shard '" + text + "' is not i/n (for example 0/4)");
    return std::stoull(s);
  };
  if (slash == std::string::npos) throw Error("--shard '" + text + "' is not i/n (for example 0/4)");
  const uint64_t i = num(text.substr(0, slash)), n = num(text.substr(slash + 1));
  if (n == 0 || i >= n) throw Error("--shard '" + text + "': need 0 <= i < n");
  shard = uint32_t(i);
  shards = uint32_t(n);
}

std::vector<std::string> shard_logs(const DatasetOptions& o, size_t* total) {
  std::error_code ec;
  if (!fs::is_directory(o.dir, ec)) throw Error("--dataset '" + o.dir + "' is not a directory");
  if (o.shards == 0 || o.shard >= o.shards)
    throw Error("shard " + std::to_string(o.shard) + " of " + std::to_string(o.shards) + " does not exist");
  std::vector<std::string> logs;
  for (const std::string& path : io::logs_in_directory(o.dir)) logs.push_back(fs::path(path).filename().string());
  if (logs.empty()) throw Error("--dataset '" + o.dir + "' holds no .h5 log");
  if (total) *total = logs.size();
  std::vector<std::string> mine;
  for (size_t k = o.shard; k < logs.size(); k += o.shards) mine.push_back(logs[k]);
  return mine;
}

std::string dataset_output(const DatasetOptions& o, const std::string& log) {
  return (fs::path(o.out_dir) / (fs::path(log).stem().string() + "_flow4d.h5")).string();
}

namespace {

// What a killed run left of this log's output: only this shard writes it, so nobody else is using them.
void remove_stale_partials(const std::string& output) {
  const fs::path out(output);
  const std::string prefix = out.filename().string() + ".partial";
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(out.parent_path(), ec))
    if (e.path().filename().string().rfind(prefix, 0) == 0) fs::remove(e.path(), ec);
}

}  // namespace

DatasetSummary predict_dataset(Engine& engine, const DatasetOptions& o, const DatasetProgress& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  DatasetSummary s;
  const std::vector<std::string> logs = shard_logs(o, &s.logs);
  s.in_shard = logs.size();
  std::error_code ec;
  if (fs::exists(o.out_dir, ec) && fs::equivalent(o.out_dir, o.dir, ec))
    throw Error("--out-dir must not be the dataset directory");
  fs::create_directories(o.out_dir, ec);
  if (ec) throw Error("cannot create --out-dir '" + o.out_dir + "': " + ec.message());
  auto tell = [&](const std::string& log, const std::string& what) {
    if (progress) progress(log, what);
  };
  for (const std::string& log : logs) {
    const std::string input = (fs::path(o.dir) / log).string(), output = dataset_output(o, log);
    if (fs::exists(output) && !o.force) {
      ++s.skipped;
      tell(log, "skip");
      continue;
    }
    tell(log, "run");
    remove_stale_partials(output);
    try {
      OpenSceneFlowLog source(input);
      std::vector<std::string> inputs{input};
      if (!engine.model_info().untrained) inputs.push_back(engine.model_info().source);
      FlowFileSink sink(output, o.force, inputs);
      s.frames += predict_log(engine, source, sink).frames;
      ++s.done;
      tell(log, "done");
    } catch (const Interrupted&) {
      throw;  // the whole run stops; the finished logs stay, this one leaves nothing
    } catch (const Error& e) {
      s.failures.push_back(log + ": " + e.what());
      tell(log, std::string("fail: ") + e.what());
    }
  }
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

}  // namespace flow4d
