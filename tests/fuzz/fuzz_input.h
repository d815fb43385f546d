#pragma once
// libFuzzer harness support: the readers take paths, so each input goes to a private temporary file.
// A flow4d::Error is the expected answer to a bad file; any other exception is a bug and aborts the run.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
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

template <class F>
int run(const uint8_t* data, size_t size, const char* suffix, F&& read) {
  const std::string& path = scratch(suffix);
  std::ofstream(path, std::ios::binary | std::ios::trunc)
      .write(reinterpret_cast<const char*>(data), std::streamsize(size));
  try {
    read(path);
  } catch (const flow4d::Error&) {
    // refused with a message: the right answer
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz: not a flow4d::Error: %s\n", e.what());
    std::abort();
  }
  return 0;
}

}  // namespace flow4d::fuzz
