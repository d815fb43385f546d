#pragma once
// Where flow4d keeps what it learns about a device between runs (conv tuning, compiled pipelines), and the
// hash that names those files: FNV-1a, the same value on every build and standard library.
#include <cstdint>
#include <string>
#include <string_view>

#include "core/runtime_options.h"

namespace flow4d::io {

// The runtime's cache directory ($XDG_CACHE_HOME/flow4d, else $HOME/.cache/flow4d, as read at the API
// edge), else flow4d in the system's temporary directory.
std::string cache_directory(const core::RuntimeOptions& runtime);

uint64_t fnv1a(std::string_view bytes);

}  // namespace flow4d::io
