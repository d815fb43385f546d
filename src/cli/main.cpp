// The `flow4d` command: one subcommand per job, each in its own *_command.cpp.
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <vector>

#include "commands.h"
#include "flow4d/error.h"
#include "flow4d/interrupt.h"

namespace {

// The first Ctrl-C (or SIGTERM) asks the running command to stop at its next frame, sweep or step, where
// it removes what it had begun; a second one ends the process at once (the next writer into that
// directory removes the temporaries it left).
void on_signal(int sig) {
  if (flow4d::stop_requested()) {
    ::signal(sig, SIG_DFL);
    ::raise(sig);
    return;
  }
  flow4d::request_stop();
  static const char note[] = "\nflow4d: stopping after the current step (press Ctrl-C again to quit at once)\n";
  (void)!::write(2, note, sizeof note - 1);
}

void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  for (int sig : {SIGINT, SIGTERM}) ::sigaction(sig, &sa, nullptr);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace flow4d::cli;
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // keep stdout and stderr lines in order when piped
  CLI::App app{"flow4d-vk: Flow4D LiDAR scene flow on any Vulkan device"};
  app.require_subcommand(1);
  app.fallthrough();  // `flow4d infer --device 1 ...` as well as `flow4d --device 1 infer ...`
  GlobalOptions global;
  app.add_option("--device", global.device,
                 "Vulkan device: index or name substring (default: FLOW4D_DEVICE, else the best device)");

  std::vector<std::pair<CLI::App*, Action>> commands;
  auto add = [&](auto adder) {
    const size_t before = app.get_subcommands({}).size();
    Action action = adder(app, global);
    commands.emplace_back(app.get_subcommands({})[before], std::move(action));
  };
  add(add_demo_command);
  add(add_devices_command);
  add(add_selftest_command);
  add(add_infer_command);
  add(add_weights_command);
  add(add_eval_command);
  add(add_render_command);
  add(add_synth_command);
  add(add_convert_command);
  add(add_submit_command);
  add(add_train_command);
  add(add_tune_command);
  add(add_transform_command);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    for (auto& [sub, action] : commands) {
      if (!sub->parsed()) continue;
      // Only the commands whose calls look at the stop flag (flow4d/interrupt.h) take Ctrl-C over; the others
      // keep the default, so one Ctrl-C still ends them at once.
      for (const char* stops : {"infer", "convert", "submit", "train", "demo"})
        if (sub->get_name() == stops) install_signal_handlers();
      return action();
    }
  } catch (const flow4d::Interrupted& e) {
    std::fprintf(stderr, "flow4d: %s\n", e.what());
    return 130;  // as a shell reports a command ended by SIGINT
  } catch (const flow4d::Error& e) {
    std::fprintf(stderr, "flow4d: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "flow4d: internal error: %s\n", e.what());
    return 2;
  }
  return 0;
}
