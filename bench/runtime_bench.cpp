// The runtime's own costs: transfers and a memory-bound kernel against its CPU twin.
#include <benchmark/benchmark.h>

#include <vector>

#include "bench/bench_context.h"
#include "host_ref/axpy.h"
#include "ops/axpy.h"
#include "vk/sequence.h"

namespace flow4d::bench {
namespace {

void BM_Upload(benchmark::State& state) {
  const size_t bytes = size_t(state.range(0)) << 20;
  std::vector<char> host(bytes, 1);
  vk::Buffer buf(context(), bytes);
  for (auto _ : state) buf.upload(host.data(), bytes);
  state.SetBytesProcessed(int64_t(state.iterations()) * bytes);
}
BENCHMARK(BM_Upload)->Arg(1)->Arg(64)->Unit(benchmark::kMillisecond);

void BM_Download(benchmark::State& state) {
  const size_t bytes = size_t(state.range(0)) << 20;
  std::vector<char> host(bytes);
  vk::Buffer buf(context(), bytes);
  for (auto _ : state) buf.download(host.data(), bytes);
  state.SetBytesProcessed(int64_t(state.iterations()) * bytes);
}
BENCHMARK(BM_Download)->Arg(1)->Arg(64)->Unit(benchmark::kMillisecond);

// GPU time per dispatch from timestamps; bytes = 3 floats moved per element.
void BM_AxpyVulkan(benchmark::State& state) {
  const size_t n = size_t(state.range(0));
  vk::Buffer x(context(), n * 4), y(context(), n * 4);
  x.upload(std::vector<float>(n, 1.0f));
  y.upload(std::vector<float>(n, 2.0f));
  vk::Sequence seq(context());
  for (auto _ : state) {
    ops::axpy(seq, x, y, n, 0.5f);
    seq.run();
    state.SetIterationTime(gpu_ns(seq) * 1e-9);
  }
  state.SetBytesProcessed(int64_t(state.iterations()) * n * 12);
}
BENCHMARK(BM_AxpyVulkan)->Arg(1 << 16)->Arg(1 << 22)->UseManualTime()->Unit(benchmark::kMillisecond);

void BM_AxpyHostRef(benchmark::State& state) {
  const size_t n = size_t(state.range(0));
  std::vector<float> x(n, 1.0f), y(n, 2.0f);
  for (auto _ : state) {
    ref::axpy(0.5f, x, y);
    benchmark::DoNotOptimize(y.data());
  }
  state.SetBytesProcessed(int64_t(state.iterations()) * n * 12);
}
BENCHMARK(BM_AxpyHostRef)->Arg(1 << 16)->Arg(1 << 22)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace flow4d::bench
