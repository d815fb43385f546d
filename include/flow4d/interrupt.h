#pragma once
// Stopping a long call cleanly. The calls that run over many frames, sweeps or steps (predict_log,
// predict_dataset, write_submission, write_opensceneflow_log, train_model) look at one process-wide flag
// between units of work; once request_stop() has set it they throw flow4d::Interrupted, and every output
// they had begun is removed, so an interrupted command leaves nothing behind. The `flow4d` command sets it
// from its SIGINT / SIGTERM handler; a program of its own may do the same.
#include "flow4d/error.h"
#include "flow4d/export.h"

namespace flow4d {

class FLOW4D_API Interrupted : public Error {
 public:
  Interrupted() : Error("interrupted; nothing half-written was left behind") {}
};

FLOW4D_API void request_stop();    // async-signal-safe: may be called from a signal handler
FLOW4D_API bool stop_requested();  // whether request_stop() was called since the last clear_stop()
FLOW4D_API void clear_stop();
FLOW4D_API void throw_if_stop_requested();  // throws Interrupted once request_stop() was called

}  // namespace flow4d
