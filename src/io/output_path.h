#pragma once
// Every file a command writes goes through this check first: an existing file is replaced only when the
// user asked (--force), and an input is never written over, --force or not.
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <span>
#include <string>

namespace flow4d::io {

// Throws a flow4d::Error naming the path when `path` exists and `force` is false, or when it is the same
// file as one of `inputs` (empty strings are ignored). Call it before any work, so nothing is lost to a refusal.
void check_output_path(const std::string& path, bool force, std::initializer_list<std::string> inputs = {});
void check_output_path(const std::string& path, bool force, std::span<const std::string> inputs);

// Writes `bytes` to a temporary name beside `path` (unique to this process), checks every write and the
// close, and renames it to `path`. On any failure (a full disk, a missing directory) the temporary file is
// removed, `path` is left as it was, and the flow4d::Error says why.
void write_file_atomically(const std::string& path, const std::string& bytes);

// The same for output written in pieces: write() as often as needed, then commit(). Destroyed without
// commit() (an exception, a refusal half-way), it removes the temporary file and leaves `path` alone.
class AtomicFile {
 public:
  explicit AtomicFile(std::string path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  void write(const void* data, size_t bytes);
  void commit();
  uint64_t written() const { return written_; }

 private:
  [[noreturn]] void fail(const char* what, int err);
  std::string path_, partial_;
  int fd_ = -1;
  uint64_t written_ = 0;
};

}  // namespace flow4d::io
