#include "io/output_path.h"

#include <filesystem>

#include "flow4d/error.h"

namespace flow4d::io {

void check_output_path(const std::string& path, bool force, std::initializer_list<std::string> inputs) {
  namespace fs = std::filesystem;
  if (path.empty()) throw Error("empty output path");
  std::error_code ec;
  if (!fs::exists(path, ec)) return;
  for (const std::string& in : inputs)
    if (!in.empty() && fs::equivalent(path, in, ec)) throw Error("output '" + path + "' is the input '" + in + "'; refusing to write into it");
  if (fs::is_directory(path, ec)) throw Error("output '" + path + "' is a directory");
  if (!force) throw Error("output '" + path + "' exists; pass --force to replace it");
}

}  // namespace flow4d::io
