#include "io/cache_dir.h"

#include <filesystem>

namespace flow4d::io {

std::string cache_directory(const core::RuntimeOptions& runtime) {
  if (!runtime.cache_dir.empty()) return runtime.cache_dir;
  return (std::filesystem::temp_directory_path() / "flow4d").string();
}

uint64_t fnv1a(std::string_view bytes) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : bytes) h = (h ^ c) * 1099511628211ull;
  return h;
}

}  // namespace flow4d::io
