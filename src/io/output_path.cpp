#include "io/output_path.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "flow4d/error.h"
#include "io/temporaries.h"

namespace flow4d::io {

namespace fs = std::filesystem;

Inputs::Inputs(std::initializer_list<std::string> paths) {
  add(std::span<const std::string>(paths.begin(), paths.size()));
}

Inputs::Inputs(std::span<const std::string> paths) { add(paths); }

void Inputs::add(std::span<const std::string> paths) {
  for (const std::string& p : paths) add(p);
}

void Inputs::add(const std::string& path) {
  struct stat st {};
  if (path.empty() || ::stat(path.c_str(), &st) != 0) return;
  entries_.push_back({st.st_dev, st.st_ino, path});
  if (!S_ISDIR(st.st_mode)) return;
  std::error_code ec;
  for (fs::directory_iterator it(path, ec), end; !ec && it != end; it.increment(ec)) {
    struct stat f {};
    if (::stat(it->path().c_str(), &f) == 0 && S_ISREG(f.st_mode)) entries_.push_back({f.st_dev, f.st_ino, path});
  }
}

const std::string* Inputs::find(const std::string& path) const {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return nullptr;
  for (const Entry& e : entries_)
    if (e.dev == st.st_dev && e.ino == st.st_ino) return &e.path;
  return nullptr;
}

namespace {

std::string directory_of(const std::string& path) {
  const fs::path parent = fs::path(path).parent_path();
  return parent.empty() ? "." : parent.string();
}

}  // namespace

void check_writable_beside(const std::string& path) {
  std::string name;
  const int fd = create_exclusive(path, &name);
  if (fd < 0)
    throw Error("cannot write '" + path + "': cannot create a file in '" + directory_of(path) +
                "': " + std::strerror(errno));
  ::close(fd);
  ::unlink(name.c_str());
}

void check_output_path(const std::string& path, bool force, const Inputs& inputs) {
  if (path.empty()) throw Error("empty output path");
  std::error_code ec;
  const std::string dir = directory_of(path);
  if (!fs::is_directory(dir, ec))
    throw Error("cannot write '" + path + "': the directory '" + dir + "' does not exist");
  if (const std::string* in = inputs.find(path))
    throw Error("output '" + path + "' is the input '" + *in + "'; refusing to write into it, --force or not");
  const fs::file_status link = fs::symlink_status(path, ec);
  if (fs::exists(link)) {
    if (fs::is_directory(path, ec)) throw Error("output '" + path + "' is a directory");
    if (!force) throw Error("output '" + path + "' exists; pass --force to replace it");
  }
  check_writable_beside(path);
}

void check_distinct_outputs(const std::vector<std::string>& outputs) {
  std::vector<std::string> seen;
  for (const std::string& out : outputs) {
    if (out.empty()) continue;
    std::error_code ec;
    std::string key = fs::weakly_canonical(out, ec).string();
    if (ec) key = fs::absolute(out).lexically_normal().string();
    for (size_t i = 0; i < seen.size(); ++i)
      if (seen[i] == key) throw Error("two outputs of this command are the same file: '" + out + "'");
    seen.push_back(key);
  }
}

void write_file_atomically(const std::string& path, const std::string& bytes, Existing existing) {
  AtomicFile f(path, existing);
  f.write(bytes.data(), bytes.size());
  f.commit();
}

AtomicFile::AtomicFile(std::string path, Existing existing)
    : path_(publish_target(path, existing)), existing_(existing) {
  reap_stale_temporaries(path_);
  fd_ = create_exclusive(path_, &partial_);
  if (fd_ < 0) {
    partial_.clear();
    fail("cannot create a temporary file beside it", errno);
  }
}

AtomicFile::~AtomicFile() {
  if (fd_ >= 0) ::close(fd_);
  if (!partial_.empty()) ::unlink(partial_.c_str());
}

void AtomicFile::fail(const char* what, int err) {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  if (!partial_.empty()) ::unlink(partial_.c_str());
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
  if (existing_ == Existing::replace) keep_permissions_of(path_, fd_);
  if (::fsync(fd_) != 0) fail("fsync", errno);
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) fail("close", errno);
  if (existing_ == Existing::replace) {
    if (::rename(partial_.c_str(), path_.c_str()) != 0) fail("rename", errno);
  } else if (const int err = publish_no_replace(partial_, path_); err != 0) {
    if (err != EEXIST) fail("rename", err);
    ::unlink(partial_.c_str());
    partial_.clear();
    throw Error("'" + path_ +
                "' appeared while this command ran (another process wrote it?): it is left as it is and this "
                "result is not written; pass --force to replace it");
  }
  partial_.clear();
}

TempDir::TempDir(const std::string& path) : final_(path) {
  reap_stale_temporaries(final_);
  if (!create_exclusive_directory(final_, &dir_))
    throw Error("cannot create a temporary directory beside '" + final_ + "': " + std::strerror(errno));
}

TempDir::~TempDir() {
  std::error_code ec;
  if (!dir_.empty()) fs::remove_all(dir_, ec);
}

void TempDir::publish(Existing existing) {
  std::error_code ec;
  std::string aside;
  if (existing == Existing::replace && fs::exists(fs::symlink_status(final_, ec))) {
    aside = temporary_name(final_);  // a name the reaper knows, should we die before removing it
    if (::rename(final_.c_str(), aside.c_str()) != 0)
      throw Error("cannot move the old '" + final_ + "' aside: " + std::strerror(errno));
  }
  if (const int err = publish_no_replace(dir_, final_); err != 0) {
    if (!aside.empty()) ::rename(aside.c_str(), final_.c_str());
    if (err == EEXIST || err == ENOTEMPTY)
      throw Error("'" + final_ + "' appeared while this command ran: it is left as it is and this result is not " +
                  "written; pass --force to replace it");
    throw Error("cannot move '" + dir_ + "' to '" + final_ + "': " + std::strerror(err));
  }
  dir_.clear();
  if (!aside.empty()) fs::remove_all(aside, ec);
}

namespace {

// The length of the UTF-8 sequence starting at s[i], or 0 if it is not one.
size_t utf8_length(const std::string& s, size_t i) {
  const auto c = static_cast<unsigned char>(s[i]);
  const size_t n = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xe ? 3 : (c >> 3) == 0x1e ? 4 : 0;
  if (n == 0 || i + n > s.size() || (n == 2 && c < 0xc2)) return 0;
  for (size_t k = 1; k < n; ++k)
    if ((static_cast<unsigned char>(s[i + k]) >> 6) != 0x2) return 0;
  return n;
}

}  // namespace

void check_path_component(const std::string& name, const std::string& what) {
  auto refuse = [&](const std::string& why) { throw Error(what + " '" + name + "' " + why); };
  if (name.empty()) refuse("is empty");
  if (name == "." || name == "..") refuse("would name a directory, not a file, inside the output");
  for (size_t i = 0; i < name.size();) {
    const auto c = static_cast<unsigned char>(name[i]);
    if (c == '/' || c == '\\') refuse("has a '" + std::string(1, char(c)) + "': it would name a path, not a file");
    if (c < 0x20 || c == 0x7f) refuse("has a control character");
    const size_t n = utf8_length(name, i);
    if (n == 0) refuse("is not UTF-8");
    i += n;
  }
}

}  // namespace flow4d::io
