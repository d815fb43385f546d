#pragma once
// The options that say where frames come from, shared by `infer` and `convert`.
#include <memory>

#include "commands.h"
#include "flow4d/log.h"

namespace flow4d::cli {

void add_input_options(CLI::App* sub, InputOptions& o);
// The files named by the input options (checked against outputs before anything is read).
std::vector<std::string> input_files(const InputOptions& o);
// The frames `--input` names: an .h5 log, or a directory of sweeps with --poses.
std::unique_ptr<FrameSource> open_frames(const InputOptions& o);
// --ground auto|none|file as the engine's mode, with --ground-z.
GroundMode ground_mode(const InputOptions& o);

}  // namespace flow4d::cli
