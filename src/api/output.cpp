// flow4d::check_output_path: the writers' own rule (io/output_path.h), for callers.
#include "flow4d/output.h"

#include "io/output_path.h"

namespace flow4d {

void check_output_path(const std::string& path, bool force, const std::vector<std::string>& inputs) {
  io::check_output_path(path, force, std::span<const std::string>(inputs));
}

}  // namespace flow4d
