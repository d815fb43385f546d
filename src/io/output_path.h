#pragma once
// Every file a command writes goes through this check first: an existing file is replaced only when the
// user asked (--force), and an input is never written over, --force or not.
#include <initializer_list>
#include <string>

namespace flow4d::io {

// Throws a flow4d::Error naming the path when `path` exists and `force` is false, or when it is the same
// file as one of `inputs` (empty strings are ignored). Call it before any work, so nothing is lost to a refusal.
void check_output_path(const std::string& path, bool force, std::initializer_list<std::string> inputs = {});

// Writes `bytes` to a temporary name beside `path` (unique to this process), checks every write and the
// close, and renames it to `path`. On any failure (a full disk, a missing directory) the temporary file is
// removed, `path` is left as it was, and the flow4d::Error says why.
void write_file_atomically(const std::string& path, const std::string& bytes);

}  // namespace flow4d::io
