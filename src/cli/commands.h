#pragma once
// Each `flow4d` subcommand registers its options on the parser and returns the action to run.
#include <CLI/CLI.hpp>

#include <functional>
#include <string>

namespace flow4d::cli {

struct GlobalOptions {
  std::string device;  // --device: index or name substring
};

using Action = std::function<int()>;

Action add_devices_command(CLI::App& app, const GlobalOptions& global);
Action add_selftest_command(CLI::App& app, const GlobalOptions& global);

}  // namespace flow4d::cli
