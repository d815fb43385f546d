#include "io/output_path.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "flow4d/error.h"

namespace flow4d::io {

void check_output_path(const std::string& path, bool force, std::initializer_list<std::string> inputs) {
  check_output_path(path, force, std::span<const std::string>(inputs.begin(), inputs.size()));
}

void check_output_path(const std::string& path, bool force, std::span<const std::string> inputs) {
  namespace fs = std::filesystem;
  if (path.empty()) throw Error("empty output path");
  std::error_code ec;
  const fs::path parent = fs::path(path).parent_path();
  if (!parent.empty() && !fs::is_directory(parent, ec))
    throw Error("cannot write '" + path + "': the directory '" + parent.string() + "' does not exist");
  if (!fs::exists(path, ec)) return;
  for (const std::string& in : inputs)
    if (!in.empty() && fs::equivalent(path, in, ec))
      throw Error("output '" + path + "' is the input '" + in + "'; refusing to write into it");
  if (fs::is_directory(path, ec)) throw Error("output '" + path + "' is a directory");
  if (!force) throw Error("output '" + path + "' exists; pass --force to replace it");
}

void write_file_atomically(const std::string& path, const std::string& bytes) {
  AtomicFile f(path);
  f.write(bytes.data(), bytes.size());
  f.commit();
}

AtomicFile::AtomicFile(std::string path)
    : path_(std::move(path)), partial_(path_ + ".partial." + std::to_string(::getpid())) {
  fd_ = ::open(partial_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) fail("cannot create a temporary file beside it", errno);
}

AtomicFile::~AtomicFile() {
  if (fd_ >= 0) ::close(fd_);
  if (!partial_.empty()) ::unlink(partial_.c_str());
}

void AtomicFile::fail(const char* what, int err) {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  ::unlink(partial_.c_str());
  partial_.clear();
  throw Error("writing '" + path_ + "' failed: " + what + ": " + std::strerror(err) +
              (err == ENOSPC || err == EDQUOT ? " (the disk is full)" : "") + "; nothing was written there");
}

void AtomicFile::write(const void* data, size_t bytes) {
  if (fd_ < 0) throw Error("AtomicFile: write after commit");
  const char* p = static_cast<const char*>(data);
  for (size_t done = 0; done < bytes;) {
    const ssize_t n = ::write(fd_, p + done, bytes - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) fail("write", n < 0 ? errno : EIO);
    done += size_t(n);
  }
  written_ += bytes;
}

void AtomicFile::commit() {
  if (fd_ < 0) throw Error("AtomicFile: commit twice");
  if (::fsync(fd_) != 0) fail("fsync", errno);
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) fail("close", errno);
  if (::rename(partial_.c_str(), path_.c_str()) != 0) fail("rename", errno);
  partial_.clear();
}

}  // namespace flow4d::io
