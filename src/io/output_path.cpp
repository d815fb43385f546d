#include "io/output_path.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "flow4d/error.h"

namespace flow4d::io {

void check_output_path(const std::string& path, bool force, std::initializer_list<std::string> inputs) {
  namespace fs = std::filesystem;
  if (path.empty()) throw Error("empty output path");
  std::error_code ec;
  const fs::path parent = fs::path(path).parent_path();
  if (!parent.empty() && !fs::is_directory(parent, ec))
    throw Error("cannot write '" + path + "': the directory '" + parent.string() + "' does not exist");
  if (!fs::exists(path, ec)) return;
  for (const std::string& in : inputs)
    if (!in.empty() && fs::equivalent(path, in, ec)) throw Error("output '" + path + "' is the input '" + in + "'; refusing to write into it");
  if (fs::is_directory(path, ec)) throw Error("output '" + path + "' is a directory");
  if (!force) throw Error("output '" + path + "' exists; pass --force to replace it");
}

void write_file_atomically(const std::string& path, const std::string& bytes) {
  const std::string partial = path + ".partial." + std::to_string(::getpid());
  auto fail = [&](const char* what, int err) {
    ::unlink(partial.c_str());
    throw Error("writing '" + path + "' failed: " + what + ": " + std::strerror(err) +
                (err == ENOSPC || err == EDQUOT ? " (the disk is full)" : "") + "; nothing was written there");
  };
  const int fd = ::open(partial.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail("cannot create a temporary file beside it", errno);
  for (size_t done = 0; done < bytes.size();) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : EIO;
      ::close(fd);
      fail("write", err);
    }
    done += size_t(n);
  }
  if (::fsync(fd) != 0) {
    const int err = errno;
    ::close(fd);
    fail("fsync", err);
  }
  if (::close(fd) != 0) fail("close", errno);
  if (::rename(partial.c_str(), path.c_str()) != 0) fail("rename", errno);
}

}  // namespace flow4d::io
