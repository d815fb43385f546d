#pragma once
// The one rule every file flow4d writes obeys (docs/outputs.md):
//  - the files a command reads are gathered first (Inputs), by identity (device and inode), so an output
//    that is an input through any spelling, symlink or hard link is refused, --force or not;
//  - an existing output is replaced only with --force (Existing::replace), and one that appears while the
//    command runs is not replaced without it (published with renameat2's RENAME_NOREPLACE);
//  - an output's directory must exist and take a file before any work starts (check_output_path creates
//    and removes a probe there);
//  - temporaries are created exclusively (O_EXCL | O_NOFOLLOW, a random suffix), are removed however the
//    command ends, and those a dead process left behind are removed by the next writer into that directory.
#include <sys/types.h>

#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <span>
#include <string>
#include <vector>

namespace flow4d::io {

// The files a command reads. A directory counts with every file directly in it (sweeps, predictions).
// Paths that do not exist are skipped: their readers report them.
class Inputs {
 public:
  Inputs() = default;
  Inputs(std::initializer_list<std::string> paths);
  Inputs(std::span<const std::string> paths);  // NOLINT: implicit, as the lists it replaces
  Inputs(const std::vector<std::string>& paths) : Inputs(std::span<const std::string>(paths)) {}  // NOLINT
  void add(const std::string& path);
  void add(std::span<const std::string> paths);
  // The input (as the caller spelt it) that `path` is the same file as, or nullptr.
  const std::string* find(const std::string& path) const;

 private:
  struct Entry {
    dev_t dev;
    ino_t ino;
    std::string path;
  };
  std::vector<Entry> entries_;
};

// Throws a flow4d::Error naming the path unless it may be written: not empty, none of `inputs`, not an
// existing file without `force`, not a directory, and its directory exists and is writable. Call it before
// any work, so nothing is lost to a refusal.
void check_output_path(const std::string& path, bool force, const Inputs& inputs = {});

// Throws when two of one command's outputs (empty ones ignored) name the same file.
void check_distinct_outputs(const std::vector<std::string>& outputs);

// Throws unless a file can be created in the directory of `path` (found by creating and removing one:
// access(2) says yes to root on a read-only mount).
void check_writable_beside(const std::string& path);

// What publishing does with a file already at the output's name.
enum class Existing { refuse, replace };
inline Existing existing_for(bool force) { return force ? Existing::replace : Existing::refuse; }

// Writes `bytes` to an exclusive temporary beside `path`, checks every write and the close, and publishes
// it at `path`. On any failure the temporary is removed, `path` is left as it was and the Error says why.
void write_file_atomically(const std::string& path, const std::string& bytes, Existing existing);

// The same for output written in pieces: write() as often as needed, then commit(). Destroyed without
// commit() (an exception, a refusal half-way), it removes the temporary and leaves `path` alone.
// Replacing keeps the replaced file's permission bits and, through a symlink, replaces the file it names.
class AtomicFile {
 public:
  AtomicFile(std::string path, Existing existing);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  void write(const void* data, size_t bytes);
  void commit();
  uint64_t written() const { return written_; }

 private:
  [[noreturn]] void fail(const char* what, int err);
  std::string path_, partial_;
  Existing existing_;
  int fd_ = -1;
  uint64_t written_ = 0;
};

// A directory of outputs built under an exclusive temporary name beside `path` and published whole.
class TempDir {
 public:
  explicit TempDir(const std::string& path);
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return dir_; }
  void publish(Existing existing);  // moves it to the final name (an old directory there only if replace)

 private:
  std::string final_, dir_;
};

// Refuses (flow4d::Error naming `what`) a name from data that would not stay one path component: empty,
// "." or "..", a '/', a '\\', a control character, or bytes that are not UTF-8.
void check_path_component(const std::string& name, const std::string& what);

}  // namespace flow4d::io
