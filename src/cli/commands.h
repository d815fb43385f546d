#pragma once
// Each `flow4d` subcommand registers its options on the parser and returns the action to run.
#include <CLI/CLI.hpp>

#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "flow4d/engine.h"
#include "flow4d/log.h"

namespace flow4d::cli {

struct GlobalOptions {
  std::string device;  // --device: index or name substring
};

using Action = std::function<int()>;

Action add_devices_command(CLI::App& app, const GlobalOptions& global);
Action add_selftest_command(CLI::App& app, const GlobalOptions& global);
Action add_infer_command(CLI::App& app, const GlobalOptions& global);
Action add_weights_command(CLI::App& app, const GlobalOptions& global);
Action add_demo_command(CLI::App& app, const GlobalOptions& global);
Action add_eval_command(CLI::App& app, const GlobalOptions& global);
Action add_render_command(CLI::App& app, const GlobalOptions& global);
Action add_synth_command(CLI::App& app, const GlobalOptions& global);
Action add_convert_command(CLI::App& app, const GlobalOptions& global);
Action add_submit_command(CLI::App& app, const GlobalOptions& global);
Action add_train_command(CLI::App& app, const GlobalOptions& global);
Action add_tune_command(CLI::App& app, const GlobalOptions& global);
Action add_transform_command(CLI::App& app, const GlobalOptions& global);
// Each in its own file: <name>_command.cpp.

// Where frames come from: an .h5 log, or a directory of sweeps with a trajectory (flow4d/sweeps.h).
struct InputOptions {
  std::string input;
  std::string poses, pose_format = "kitti", calib, match = "order", ground = "file", extrinsic;
  double match_tolerance = 0.02, z_offset = 0;
  std::optional<double> ground_z;  // --ground auto: the expected ground height at the origin
};

struct InferOptions : InputOptions {
  InferOptions();
  std::string weights, output, frames, trace;
  bool untrained = false, check = false, profile = false, force = false;
  std::string baseline;  // "pose": ego-motion flow only, no model
  uint32_t seed = 1, num_frames = 0;
  size_t profile_layers = 12;
  std::string block;             // --untrained: the block type (empty: STDB-P)
  std::string model = "flow4d";  // --untrained: the model (flow4d, deltaflow)
  Backend backend = Backend::Vulkan;
  Precision precision = Precision::FP32;
  double check_tolerance = 1e-4;
  size_t max_points = 2000000;
  std::string dataset, out_dir, shard;  // --dataset DIR --out-dir OUT --shard i/n
  std::string into_log;                 // --into-log NAME: the flow as dataset NAME in a copy of the log
  bool in_place = false;                // --in-place: into the log itself
};
// The body of `flow4d infer`, shared with `flow4d demo`.
int run_infer(const InferOptions& options, const GlobalOptions& global);

}  // namespace flow4d::cli
