#pragma once
// Where flow4d keeps what it learns about a device between runs (conv tuning, compiled pipelines), and the
// hash that names those files: FNV-1a, the same value on every build and standard library.
#include <cstdint>
#include <string>
#include <string_view>

namespace flow4d::io {

// $XDG_CACHE_HOME/flow4d, else $HOME/.cache/flow4d, else flow4d in the system's temporary directory.
std::string cache_directory();

uint64_t fnv1a(std::string_view bytes);

}  // namespace flow4d::io
