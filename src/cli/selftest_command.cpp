// `flow4d selftest`: proves the chosen device computes what the CPU reference computes, op by op.
#include <cstdio>

#include "check/device_check.h"
#include "cli/commands.h"
#include "vk/context.h"
#include "api/runtime_environment.h"

namespace flow4d::cli {

Action add_selftest_command(CLI::App& app, const GlobalOptions& global) {
  auto* sub = app.add_subcommand("selftest", "Run every op family and the whole model on the device against the CPU reference");
  static check::CheckOptions o;
  static bool validation = false;
  sub->add_option("--seed", o.seed, "seed of the generated scene and weights")->capture_default_str();
  sub->add_flag("--av2-scale", o.av2_scale, "about 100 k points per frame instead of a few thousand");
  sub->add_flag("--validation", validation, "with the Vulkan validation layer (as FLOW4D_VALIDATION=1)");
  return [&global] {
    vk::Context ctx({.device = global.device, .validation = validation, .runtime = api::runtime_options_from_environment()});
    std::printf("selftest on %s [%s], a generated %s 5-frame window; integers must be identical, floats within 1e-5 "
                "relative, flow within 1e-4 m\n",
                ctx.info().name.c_str(), ctx.info().type.c_str(), o.av2_scale ? "AV2-scale" : "small");
    std::printf("(GPU times from timestamps; a kernel's first use may include its pipeline compilation)\n");
    const auto results = check::run_device_checks(ctx, o);
    int failed = 0;
    for (const auto& r : results) {
      std::printf("  %-4s %-38s %-34s %-40s %9.2f ms\n", r.pass ? "ok" : "FAIL", r.op.c_str(), r.size.c_str(),
                  r.measure.c_str(), r.gpu_ms);
      failed += !r.pass;
    }
    if (ctx.validation_enabled()) {
      std::printf("validation: %llu errors, %llu warnings\n", static_cast<unsigned long long>(ctx.validation_errors()),
                  static_cast<unsigned long long>(ctx.validation_warnings()));
      failed += ctx.validation_errors() > 0;
    }
    std::printf("selftest: %s (%d of %zu checks failed)\n", failed ? "FAIL" : "PASS", failed, results.size());
    return failed ? 1 : 0;
  };
}

}  // namespace flow4d::cli
