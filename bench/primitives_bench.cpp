// The device's sorting and scanning primitives on their own, at the sizes a sample gives them: the radix
// sort's histogram scans (16 digits x tiles), a level's sites, a sweep window's points and an AV2 grid's
// occupancy words. GPU time from timestamps, every pipeline run once before timing (llvmpipe compiles
// at the first dispatch).
#include <benchmark/benchmark.h>

#include <numeric>
#include <random>
#include <vector>

#include "bench/bench_context.h"
#include "ops/scan.h"
#include "ops/sort.h"
#include "vk/sequence.h"

namespace flow4d::bench {
namespace {

void BM_ScanVulkan(benchmark::State& state) {
  const uint32_t n = uint32_t(state.range(0));
  vk::Buffer in(context(), uint64_t(n) * 4), out(context(), uint64_t(n) * 4), total(context(), 4);
  in.upload(std::vector<uint32_t>(n, 3));
  auto once = [&] {
    vk::Sequence seq(context());
    ops::exclusive_scan(seq, in, out, n, total);
    seq.run();
    return gpu_ns(seq);
  };
  once();
  for (auto _ : state) state.SetIterationTime(double(once()) * 1e-9);
  state.counters["values/s"] = benchmark::Counter(double(n) * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ScanVulkan)
    ->Arg(8128)
    ->Arg(74000)
    ->Arg(520000)
    ->Arg(1310720)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond);

// (key, index) pairs with random keys of the given bits, as voxelization sorts them.
void BM_SortVulkan(benchmark::State& state) {
  const uint32_t n = uint32_t(state.range(0)), bits = uint32_t(state.range(1));
  std::vector<uint32_t> pairs(2 * size_t(n));
  std::mt19937 rng(1);
  for (uint32_t i = 0; i < n; ++i) pairs[2 * i] = rng() & uint32_t((uint64_t(1) << bits) - 1), pairs[2 * i + 1] = i;
  vk::Buffer buf(context(), uint64_t(n) * 8);
  auto once = [&] {
    buf.upload(pairs);
    vk::Sequence seq(context());
    ops::sort_pairs(seq, buf, n, 0, bits);
    seq.run();
    return gpu_ns(seq);
  };
  once();
  for (auto _ : state) state.SetIterationTime(double(once()) * 1e-9);
  state.counters["pairs/s"] = benchmark::Counter(double(n) * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SortVulkan)->Args({520000, 26})->Args({520000, 17})->UseManualTime()->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace flow4d::bench
