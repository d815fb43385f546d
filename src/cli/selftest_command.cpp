// `flow4d selftest`: proves the chosen device computes what the CPU reference computes.
#include <chrono>
#include <cstdio>
#include <cstring>
#include <vector>

#include "cli/commands.h"
#include "host_ref/axpy.h"
#include "ops/axpy.h"
#include "vk/context.h"
#include "vk/sequence.h"

namespace flow4d::cli {

Action add_selftest_command(CLI::App& app, const GlobalOptions& global) {
  auto* sub = app.add_subcommand("selftest", "Run a kernel on the device and compare it with the CPU reference");
  static uint64_t n = 1 << 20;
  sub->add_option("-n,--elements", n, "number of floats")->capture_default_str()->check(CLI::Range(uint64_t(0), uint64_t(1) << 28));
  return [&global] {
    vk::Context ctx({.device = global.device});
    std::printf("device: %s [%s]\n", ctx.info().name.c_str(), ctx.info().type.c_str());
    std::vector<float> x(n), y(n);
    for (uint64_t i = 0; i < n; ++i) {
      x[i] = float(i % 1000) * 0.001f - 0.5f;
      y[i] = float((i * 7919) % 1013) * 0.01f;
    }
    vk::Buffer bx(ctx, n * 4), by(ctx, n * 4);
    bx.upload(x);
    by.upload(y);
    vk::Sequence seq(ctx);
    ops::axpy(seq, bx, by, n, 1.5f, 0.25f);
    const auto t0 = std::chrono::steady_clock::now();
    seq.run();
    const double wall_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const auto got = by.download_as<float>(n);
    ref::axpy(1.5f, x, y, 0.25f);
    uint64_t mismatches = 0;
    for (uint64_t i = 0; i < n; ++i) mismatches += std::memcmp(&got[i], &y[i], 4) != 0;
    uint64_t gpu_ns = 0;
    for (const auto& t : seq.timings()) gpu_ns += t.ns();
    std::printf("axpy on %llu floats: %llu mismatches against host_ref (bitwise); GPU %.3f ms, submit+wait %.3f ms\n",
                static_cast<unsigned long long>(n), static_cast<unsigned long long>(mismatches), gpu_ns * 1e-6, wall_ms);
    if (ctx.validation_enabled())
      std::printf("validation: %llu errors, %llu warnings\n", static_cast<unsigned long long>(ctx.validation_errors()),
                  static_cast<unsigned long long>(ctx.validation_warnings()));
    const bool ok = mismatches == 0 && ctx.validation_errors() == 0;
    std::printf("selftest: %s\n", ok ? "PASS" : "FAIL");
    return ok ? 0 : 1;
  };
}

}  // namespace flow4d::cli
