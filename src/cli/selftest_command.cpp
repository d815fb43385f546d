// `flow4d selftest`: every op family and the whole model on the device against the CPU reference
// (flow4d/selftest.h).
#include <cstdio>

#include "commands.h"
#include "flow4d/selftest.h"

namespace flow4d::cli {

Action add_selftest_command(CLI::App& app, const GlobalOptions& global) {
  auto* sub =
      app.add_subcommand("selftest", "Run every op family and the whole model on the device against the CPU reference");
  static SelftestOptions o;
  sub->add_option("--seed", o.seed, "seed of the generated scene and weights")->capture_default_str();
  sub->add_flag("--av2-scale", o.av2_scale, "about 100 k points per frame instead of a few thousand");
  sub->add_flag("--validation", o.validation, "with the Vulkan validation layer (as FLOW4D_VALIDATION=1)");
  return [&global] {
    o.device = global.device;
    std::printf(
        "selftest: a generated %s 5-frame window; integers must be identical, floats within 1e-5 relative, "
        "flow within 1e-4 m\n(GPU times from timestamps; a kernel's first use may include its pipeline "
        "compilation)\n",
        o.av2_scale ? "AV2-scale" : "small");
    const SelftestReport report = selftest(o);
    std::printf("device: %s [%s]\n", report.device.c_str(), report.device_type.c_str());
    for (const SelftestCheck& r : report.checks)
      std::printf("  %-4s %-38s %-34s %-40s %9.2f ms\n", r.pass ? "ok" : "FAIL", r.op.c_str(), r.size.c_str(),
                  r.measure.c_str(), r.gpu_ms);
    if (report.validation)
      std::printf("validation: %llu errors, %llu warnings\n", static_cast<unsigned long long>(report.validation_errors),
                  static_cast<unsigned long long>(report.validation_warnings));
    std::printf("selftest: %s (%zu of %zu checks failed)\n", report.passed() ? "PASS" : "FAIL", report.failed,
                report.checks.size());
    return report.passed() ? 0 : 1;
  };
}

}  // namespace flow4d::cli
