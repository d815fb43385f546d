#pragma once
// Every file a command writes goes through this check first: an existing file is replaced only when the
// user asked (--force), and an input is never written over, --force or not.
#include <initializer_list>
#include <string>

namespace flow4d::io {

// Throws a flow4d::Error naming the path when `path` exists and `force` is false, or when it is the same
// file as one of `inputs` (empty strings are ignored). Call it before any work, so nothing is lost to a refusal.
void check_output_path(const std::string& path, bool force, std::initializer_list<std::string> inputs = {});

}  // namespace flow4d::io
