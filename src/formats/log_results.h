#pragma once
// OpenSceneFlow's in-log results: a method's flow stored as one more dataset (float32 [N, 3], named after
// the method) inside each frame's group of a log, the layout OpenSceneFlow's save mode writes and its
// viewer reads. The log is read into memory, the results added there, and the image written to the
// output in one checked, atomic step (io::write_file_atomically): a copy by default, the log itself
// only when asked (in_place), and never half-written.
#include <cstdint>
#include <string>
#include <vector>

#include "io/output_path.h"

namespace flow4d::io {

class LogResultWriter {
 public:
  // `out` must not exist unless `force` (and must not be `log` unless `in_place`); a frame that already
  // holds a dataset `name` has it replaced only with `force`.
  // `inputs`: what else the run reads (the weights), never written over. In place, a symlinked log has
  // the file it names replaced (its mode kept); a log with several hard links is refused.
  LogResultWriter(const std::string& log, const std::string& out, const std::string& name, bool in_place, bool force,
                  Inputs inputs = {});
  ~LogResultWriter();
  LogResultWriter(const LogResultWriter&) = delete;
  LogResultWriter& operator=(const LogResultWriter&) = delete;
  void write(const std::string& timestamp, const std::vector<float>& flow);
  void commit();
  const std::string& output() const { return out_; }

 private:
  std::string log_, out_, name_;
  bool force_, in_place_;
  int64_t file_ = -1;
};

}  // namespace flow4d::io
