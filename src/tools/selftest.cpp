// flow4d::selftest: the device checks (src/check/) on the chosen device, in the public vocabulary.
#include "flow4d/selftest.h"

#include "api/runtime_environment.h"
#include "check/device_check.h"
#include "vk/context.h"

namespace flow4d {

SelftestReport selftest(const SelftestOptions& o) {
  vk::Context ctx({.device = o.device, .validation = o.validation, .runtime = api::runtime_options_from_environment()});
  SelftestReport report;
  report.device = ctx.info().name;
  report.device_type = ctx.info().type;
  for (const check::CheckResult& r : check::run_device_checks(ctx, {o.seed, o.av2_scale})) {
    report.checks.push_back({r.op, r.size, r.measure, r.pass, r.gpu_ms});
    report.failed += !r.pass;
  }
  report.validation = ctx.validation_enabled();
  if (report.validation) {
    report.validation_errors = ctx.validation_errors();
    report.validation_warnings = ctx.validation_warnings();
    report.failed += report.validation_errors > 0;
  }
  return report;
}

}  // namespace flow4d
