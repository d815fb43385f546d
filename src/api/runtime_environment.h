#pragma once
// The one reader of the environment (core/runtime_options.h lists the variables).
#include "core/runtime_options.h"

namespace flow4d::api {

// The variables as they are now. The CPU executor's process-wide choices (its kernels and glibc's
// thresholds) are applied as well, since every path into the engine calls this first.
core::RuntimeOptions runtime_options_from_environment();

}  // namespace flow4d::api
