#pragma once
// libFuzzer harness support: the readers take paths, so each input goes to a private temporary file; the
// parameter harness reads numbers from the input itself (Bytes). A flow4d::Error is the expected answer to
// a bad input; any other exception is a bug and aborts the run.
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <string>

#include "flow4d/error.h"

namespace flow4d::fuzz {

inline const std::string& scratch(const char* suffix) {
  static const std::string path = std::string(std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp") +
                                  "/flow4d_fuzz_" + std::to_string(::getpid()) + suffix;
  return path;
}

// Runs `f`: a flow4d::Error is a refusal, the right answer; any other exception aborts the run.
template <class F>
int guarded(F&& f) {
  try {
    f();
  } catch (const flow4d::Error&) {
    // refused with a message: the right answer
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz: not a flow4d::Error: %s\n", e.what());
    std::abort();
  }
  return 0;
}

template <class F>
int run(const uint8_t* data, size_t size, const char* suffix, F&& read) {
  const std::string& path = scratch(suffix);
  std::ofstream(path, std::ios::binary | std::ios::trunc)
      .write(reinterpret_cast<const char*>(data), std::streamsize(size));
  return guarded([&] { read(path); });
}

// The fuzz input read front to back as numbers (the machine's byte order), for harnesses that take values
// rather than files; past the end every number reads as zero.
class Bytes {
 public:
  Bytes(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  template <class T>
  T take() {
    T v{};
    const size_t n = std::min(sizeof(T), size_);
    if (n) std::memcpy(&v, data_, n);
    data_ += n, size_ -= n;
    return v;
  }
  size_t left() const { return size_; }

 private:
  const uint8_t* data_;
  size_t size_;
};

}  // namespace flow4d::fuzz
