// Google Benchmark entry point. Vulkan benchmarks report GPU time from timestamp queries through
// manual timing (state.SetIterationTime), so host-side submission overhead shows up separately.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <memory>

#include "api/runtime_environment.h"
#include "bench/bench_context.h"
#include "flow4d/error.h"

namespace flow4d::bench {

namespace {
// Read before any benchmark runs: the CPU executor's kernels are the environment's (FLOW4D_CPU_KERNELS).
[[maybe_unused]] const bool runtime_read = (api::runtime_options_from_environment(), true);
}  // namespace

vk::Context& context() {
  static std::unique_ptr<vk::Context> ctx = [] {
    auto c = std::make_unique<vk::Context>(
        vk::ContextOptions{.validation = false, .runtime = api::runtime_options_from_environment()});
    std::fprintf(stderr, "flow4d_bench: device %s [%s]\n", c->info().name.c_str(), c->info().type.c_str());
    return c;
  }();
  return *ctx;
}

uint64_t gpu_ns(const vk::Sequence& seq) {
  uint64_t ns = 0;
  for (const auto& t : seq.timings()) ns += t.ns();
  return ns;
}

}  // namespace flow4d::bench

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  try {
    benchmark::RunSpecifiedBenchmarks();
  } catch (const flow4d::Error& e) {
    std::fprintf(stderr, "flow4d_bench: error: %s\n", e.what());
    return 1;
  }
  benchmark::Shutdown();
  return 0;
}
