// Flow4D end to end on an Argoverse-scale 5-frame input (generated: 64 beams, ~100 k points per sweep),
// on Vulkan (per-stage GPU time from timestamps) and on the CPU executor, with the 4D network's GFLOP.
// Paper figures (RTX 3090): warping 0.8 ms, voxelization 18.4, 4D network 46.4, head 0.6, total 66.2.
#include <benchmark/benchmark.h>

#include "bench/bench_context.h"
#include "host_ref/flow4d_cpu.h"
#include "model/pipeline.h"
#include "model/weights.h"
#include "synth/lidar_scene.h"

namespace flow4d::bench {
namespace {

struct Sample {
  std::vector<io::FrameData> frames;
  ref::Flow4DGraph graph;
  ref::ModelInput input;
  uint64_t flops = 0;
};

const Sample& sample() {
  static const Sample s = [] {
    Sample s;
    synth::SceneOptions o = synth::SceneOptions::av2();
    o.frames = 5;
    s.frames = synth::make_scene(o);
    s.graph = model::untrained_graph(ref::ModelConfig{}, 1);
    std::vector<ref::LogFrame> window;
    for (const auto& f : s.frames) window.push_back({f.lidar, f.ground_mask, f.pose});
    s.input = ref::prepare_input(window, s.graph.config);
    s.flops = ref::network_flops(s.graph, s.input);
    return s;
  }();
  return s;
}

void set_counters(benchmark::State& state, const Sample& s, uint32_t sites) {
  size_t points = 0;
  for (const auto& p : s.input.points) points += p.size() / 3;
  state.counters["points"] = double(points);
  state.counters["sites"] = sites;
  state.counters["network GFLOP"] = s.flops * 1e-9;
}

void BM_Flow4DVulkan(benchmark::State& state) {
  const Sample& s = sample();
  model::Executor exec(s.graph, model::Backend::Vulkan, &context());
  exec.run(s.input);  // warm-up: pipeline compilation
  model::Profile profile;
  uint32_t sites = 0;
  for (auto _ : state) {
    model::Profile one;
    sites = exec.run(s.input, false, &one).sites;
    double gpu_ms = 0;
    for (const auto& [stage, ms] : model::stage_times(one)) gpu_ms += ms;
    state.SetIterationTime(gpu_ms * 1e-3);
    profile.dispatches.insert(profile.dispatches.end(), one.dispatches.begin(), one.dispatches.end());
    profile.host.insert(profile.host.end(), one.host.begin(), one.host.end());
    profile.samples += 1;
    profile.peak_device_bytes = std::max(profile.peak_device_bytes, one.peak_device_bytes);
  }
  for (const auto& [stage, ms] : model::stage_times(profile)) state.counters[stage + " ms"] = ms;
  state.counters["peak MiB"] = profile.peak_device_bytes / double(1 << 20);
  set_counters(state, s, sites);
  double network_ms = 0;
  for (const auto& [stage, ms] : model::stage_times(profile))
    if (stage == model::kStageNetwork) network_ms = ms;
  state.counters["network GFLOP/s"] = network_ms > 0 ? s.flops * 1e-9 / (network_ms * 1e-3) : 0;
}
BENCHMARK(BM_Flow4DVulkan)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(2);

void BM_Flow4DCpu(benchmark::State& state) {
  const Sample& s = sample();
  uint32_t sites = 0;
  for (auto _ : state) sites = ref::run_flow4d_cpu(s.graph, s.input).sites;
  set_counters(state, s, sites);
}
BENCHMARK(BM_Flow4DCpu)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace
}  // namespace flow4d::bench
