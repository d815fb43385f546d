#pragma once
// The rule every writing call of flow4d keeps, for callers that write files of their own next to ours:
// an existing file is replaced only when asked, and never one of the inputs, however it is spelt.
#include <string>
#include <vector>
#include "flow4d/export.h"

namespace flow4d {

// Throws flow4d::Error unless `path` may be written: it does not exist (or `force`), it is none of
// `inputs` (the same file through any spelling or link), and its directory exists.
FLOW4D_API void check_output_path(const std::string& path, bool force, const std::vector<std::string>& inputs = {});

}  // namespace flow4d
