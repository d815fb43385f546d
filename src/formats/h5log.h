#pragma once
// OpenSceneFlow / DeFlow .h5 logs (docs/model.md §7): one group per frame named by its timestamp in
// nanoseconds, and flow4d's own output files with the same grouping.
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <span>
#include <vector>

#include "io/output_path.h"
#include "model/window_input.h"

namespace flow4d::io {

// The .h5 files directly in `dir`, full paths in name order; empty when it holds none.
std::vector<std::string> logs_in_directory(const std::string& dir);
// Log arguments as a user gives them: a directory stands for its logs_in_directory, a file for itself.
// Throws, naming `what` ("train: training log"), for a path that does not exist or a directory with no log.
std::vector<std::string> expand_log_paths(const std::vector<std::string>& args, const std::string& what);

struct FrameData {
  std::string timestamp;
  std::vector<float> lidar;          // 3 per point
  std::vector<uint8_t> ground_mask;  // empty when the file has none
  std::array<float, 16> pose{};      // city_SE3_egovehicle
  // Ground truth and evaluation fields, where present (empty otherwise).
  std::vector<float> flow;
  std::vector<uint8_t> flow_is_valid;
  std::vector<uint8_t> flow_category_indices;
  std::vector<uint8_t> eval_mask;
  std::vector<int32_t> instance;  // flow_instance_id: 0 background, else one id per object
  size_t points() const { return lidar.size() / 3; }
};

// The frames as the model's window takes them (points, ground mask, pose), viewing `frames`' memory: the one
// conversion from a read frame to the model's.
std::vector<model::LogFrame> model_frames(std::span<const FrameData> frames);

class LogReader {
 public:
  explicit LogReader(const std::string& path);
  ~LogReader();
  LogReader(const LogReader&) = delete;
  LogReader& operator=(const LogReader&) = delete;

  // Timestamps, sorted numerically.
  const std::vector<std::string>& frames() const { return frames_; }
  // Reads one frame; ground truth too when `with_truth`.
  FrameData read(size_t index, bool with_truth = false) const;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int64_t file_ = -1;
  std::vector<std::string> frames_;
};

// Builds one group per frame in memory and writes the file at commit(), under a temporary name renamed to
// `path`, so a run that fails leaves no half-written output and an existing file (replaced only with
// `force`) survives until then.
// Never writes over one of `inputs`, whatever `force` says.
class FlowWriter {
 public:
  FlowWriter(const std::string& path, bool force, const Inputs& inputs);
  ~FlowWriter();  // without commit(): removes the partial file
  FlowWriter(const FlowWriter&) = delete;
  FlowWriter& operator=(const FlowWriter&) = delete;
  void write(const std::string& timestamp, const std::vector<float>& flow, const std::vector<uint8_t>& is_dynamic);
  void commit();

 private:
  std::string path_;
  bool force_;
  int64_t file_ = -1;
};

// An HDF5 file built in memory, and written to `path` in one checked, atomic step (a temporary name in
// the same directory, then a rename); on failure (a full disk) nothing is left and the error names `path`.
int64_t create_memory_file(const std::string& name);
void save_memory_file(int64_t file, const std::string& path, Existing existing);

// A frame written by FlowWriter, read back (for evaluation and tests).
struct FlowFrame {
  std::vector<float> flow;
  std::vector<uint8_t> is_dynamic;
};
// With `result` set, the flow is the dataset of that name in the frame's group (OpenSceneFlow's in-log
// results, as `infer --into-log` writes them) and is_dynamic is left empty: those carry none.
FlowFrame read_flow(const std::string& path, const std::string& timestamp, const std::string& result = {});
// Whether frame `timestamp` of the file at `path` has a dataset `name`.
bool has_dataset(const std::string& path, const std::string& timestamp, const std::string& name);

}  // namespace flow4d::io
