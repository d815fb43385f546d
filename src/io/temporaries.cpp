#include "io/temporaries.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <random>
#include <set>

namespace flow4d::io {

namespace fs = std::filesystem;

namespace {

const std::string& host_name() {
  static const std::string name = [] {
    char buf[256] = {};
    if (::gethostname(buf, sizeof buf - 1) != 0 || !buf[0]) return std::string("localhost");
    std::string s = buf;
    for (char& c : s)
      if (c == '/') c = '_';
    return s;
  }();
  return name;
}

uint32_t random_word() {
  static std::atomic<uint64_t> counter{0};
  static const uint64_t seed = std::random_device{}();
  uint64_t x = seed + 0x9e3779b97f4a7c15ull * (counter.fetch_add(1) + 1);
  x ^= x >> 31;
  x *= 0xbf58476d1ce4e5b9ull;
  x ^= x >> 29;
  return uint32_t(x);
}

// The pid in `name` if it is a temporary (of any output) made on this host, else 0.
pid_t temporary_pid(const std::string& name) {
  const size_t mark = name.rfind(".partial.");
  if (mark == std::string::npos) return 0;
  size_t i = mark + 9, digits = 0;
  long pid = 0;
  for (; i < name.size() && name[i] >= '0' && name[i] <= '9' && digits < 9; ++i, ++digits)
    pid = pid * 10 + (name[i] - '0');
  if (digits == 0 || i + 10 > name.size() || name[i] != '.' || name[i + 9] != '.') return 0;
  for (size_t k = i + 1; k < i + 9; ++k)
    if (!std::isxdigit(static_cast<unsigned char>(name[k]))) return 0;
  return name.compare(i + 10, std::string::npos, host_name()) == 0 ? pid_t(pid) : 0;
}

}  // namespace

std::string temporary_name(const std::string& path) {
  char suffix[16];
  std::snprintf(suffix, sizeof suffix, "%08x", random_word());
  return path + ".partial." + std::to_string(::getpid()) + "." + suffix + "." + host_name();
}

int create_exclusive(const std::string& path, std::string* name) {
  for (int attempt = 0; attempt < 64; ++attempt) {
    *name = temporary_name(path);
    const int fd = ::open(name->c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0666);
    if (fd >= 0 || errno != EEXIST) return fd;
  }
  return -1;
}

bool create_exclusive_directory(const std::string& path, std::string* name) {
  for (int attempt = 0; attempt < 64; ++attempt) {
    *name = temporary_name(path);
    if (::mkdir(name->c_str(), 0777) == 0) return true;
    if (errno != EEXIST) return false;
  }
  return false;
}

void reap_stale_temporaries(const std::string& path) {
  const fs::path p(path);
  const fs::path dir = p.parent_path().empty() ? fs::path(".") : p.parent_path();
  {  // once per directory and process: writing many files into one (a TempDir of .npy files) scans it once
    static std::mutex mutex;
    static std::set<std::string> scanned;
    std::error_code ec;
    const std::lock_guard<std::mutex> lock(mutex);
    if (!scanned.insert(fs::weakly_canonical(dir, ec).string()).second) return;
  }
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const pid_t pid = temporary_pid(it->path().filename().string());
    if (pid <= 0 || pid == ::getpid() || ::kill(pid, 0) == 0 || errno != ESRCH) continue;
    std::error_code rm;
    fs::remove_all(it->path(), rm);  // a symlink planted under such a name goes, not what it points to
  }
}

int publish_no_replace(const std::string& from, const std::string& to) {
  if (::renameat2(AT_FDCWD, from.c_str(), AT_FDCWD, to.c_str(), RENAME_NOREPLACE) == 0) return 0;
  if (errno != EINVAL && errno != ENOSYS && errno != ENOTSUP) return errno;
  // A file system without RENAME_NOREPLACE: link(2) fails on an existing name as well (files only).
  std::error_code ec;
  if (!fs::is_directory(from, ec)) {
    if (::link(from.c_str(), to.c_str()) != 0) return errno;
    ::unlink(from.c_str());
    return 0;
  }
  if (fs::exists(fs::symlink_status(to, ec))) return EEXIST;
  return ::rename(from.c_str(), to.c_str()) == 0 ? 0 : errno;
}

std::string publish_target(const std::string& path, Existing existing) {
  std::error_code ec;
  if (existing != Existing::replace || !fs::is_symlink(path, ec)) return path;
  const fs::path target = fs::canonical(path, ec);
  return ec ? path : target.string();
}

void keep_permissions_of(const std::string& path, int fd) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return;
  if (::geteuid() == 0 && ::fchown(fd, st.st_uid, st.st_gid) != 0) {}  // best effort: the mode matters more
  ::fchmod(fd, st.st_mode & 07777);
}

}  // namespace flow4d::io
