// Flow4D and DeltaFlow end to end on an Argoverse-scale 5-frame input (generated: 64 beams x 1700 steps per
// sweep) and on the real AV2 sample; Flow4D also on frames at the default point limit (128 beams, about
// 1.9 M points a sweep). On Vulkan (per-stage GPU time from timestamps, peak device memory) and on the CPU
// executor, with the network's real GFLOP. DeltaFlow runs OpenSceneFlow's published configuration
// (MinkUNet18, 0.15 m voxels over +-38.4 x +-38.4 x +-3 m, a 512 x 512 x 40 grid), Flow4D its own.
// Paper figures (RTX 3090): Flow4D warping 0.8 ms, voxelization 18.4, 4D network 46.4, head 0.6, total 66.2;
// OpenSceneFlow's changelog: DeltaFlow 26 ms a sample against Flow4D's 35 ms.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <filesystem>
#include <map>
#include <memory>

#include "bench/bench_context.h"
#include "cpu/network.h"
#include "cpu/network_work.h"
#include "cpu/row_gemm.h"
#include "formats/h5log.h"
#include "model/layer_check.h"
#include "model/vulkan_network.h"
#include "model/weights.h"
#include "ops/sparse_conv.h"
#include "synth/lidar_scene.h"

namespace flow4d::bench {
namespace {

struct Sample {
  std::vector<io::FrameData> frames;
  model::ModelGraph graph;
  model::ModelInput input;
  uint64_t flops = 0;
  cpu::NetworkWork natural, sorted;  // issued by the default conv's tiles, rows in natural and in mask order
};

model::ModelConfig deltaflow_config() {
  model::ModelConfig c;
  c.model = model::kDeltaFlow;
  c.voxels.voxel = 0.15f;
  c.voxels.min = {-38.4f, -38.4f, -3.0f};
  c.voxels.max = {38.4f, 38.4f, 3.0f};
  return c;
}

Sample make_sample(std::vector<io::FrameData> frames, const model::ModelConfig& config = {}) {
  Sample s;
  s.frames = std::move(frames);
  s.graph = model::untrained_graph(config, 1);
  std::vector<model::LogFrame> window;
  for (const auto& f : s.frames) window.push_back({f.lidar, f.ground_mask, f.pose});
  s.input = model::prepare_input(window, s.graph.config);
  s.natural = cpu::network_work(s.graph, s.input, cpu::uniform_walks(s.graph, {ops::kConvRowsPerTile, false}));
  s.sorted = cpu::network_work(s.graph, s.input, cpu::uniform_walks(s.graph, {ops::kConvRowsPerTile, true}));
  s.flops = s.natural.real_flops;
  return s;
}

// Generated: 5 sweeps of 64 x 1700 rays.
std::vector<io::FrameData> generated_frames() {
  synth::SceneOptions o = synth::SceneOptions::av2();
  o.frames = 5;
  o.max_range = 75.0f;  // fill the +-51.2 m box to its corners
  return synth::make_scene(o);
}
const Sample& sample() {
  static const Sample s = make_sample(generated_frames());
  return s;
}
const Sample& deltaflow_sample() {
  static const Sample s = make_sample(generated_frames(), deltaflow_config());
  return s;
}

// Frames at the engine's default point limit: 5 sweeps of a 128-beam sensor, 128 x 15600 rays (about 1.9 M
// points each), so per-point and per-site rows exceed a 128 MiB binding and every op runs in ranges.
const Sample& large_sample() {
  static const Sample s = [] {
    synth::SceneOptions o = synth::SceneOptions::av2();
    o.frames = 5;
    o.beams = 128;
    o.azimuth_steps = 15600;
    o.max_range = 75.0f;
    return make_sample(synth::make_scene(o));
  }();
  return s;
}

// The real AV2 sample (../shared, when present) as a 5-frame window with its history clamped, as at the
// start of a log: frames 0, 0, 0, 0, 1.
std::unique_ptr<Sample> read_av2_sample(const model::ModelConfig& config) {
  const std::string path = std::string(FLOW4D_SHARED_DIR) + "/data/av2_sample/7fab2350-7eaf-3b7e-a39d-6937a4c1bede.h5";
  if (!std::filesystem::exists(path)) return nullptr;
  io::LogReader log(path);
  std::vector<io::FrameData> frames;
  for (size_t i : model::window_indices(0, 5, log.frames().size())) frames.push_back(log.read(i));
  return std::make_unique<Sample>(make_sample(std::move(frames), config));
}
const Sample* av2_sample() {
  static const std::unique_ptr<Sample> s = read_av2_sample({});
  return s.get();
}
const Sample* deltaflow_av2_sample() {
  static const std::unique_ptr<Sample> s = read_av2_sample(deltaflow_config());
  return s.get();
}

void set_counters(benchmark::State& state, const Sample& s, uint32_t sites) {
  size_t points = 0;
  for (const auto& p : s.input.points) points += p.size() / 3;
  state.counters["points"] = double(points);
  state.counters["sites"] = sites;
  state.counters["network GFLOP"] = s.flops * 1e-9;
  state.counters["issued/real natural"] = double(s.natural.issued_flops) / double(s.flops);
  state.counters["issued/real sorted"] = double(s.sorted.issued_flops) / double(s.flops);
}

void run_vulkan(benchmark::State& state, const Sample& s) {
  model::VulkanNetwork exec(context(), s.graph);
  exec.run(s.input);  // warm-up: pipeline compilation
  model::Profile profile;
  uint32_t sites = 0;
  vk::Context::WorkCounts work;
  for (auto _ : state) {
    model::Profile one;
    exec.set_profile(&one);
    sites = exec.run(s.input).sites;
    double gpu_ms = 0;
    for (const auto& [stage, ms] : model::stage_times(one)) gpu_ms += ms;
    state.SetIterationTime(gpu_ms * 1e-3);
    profile.dispatches.insert(profile.dispatches.end(), one.dispatches.begin(), one.dispatches.end());
    profile.host.insert(profile.host.end(), one.host.begin(), one.host.end());
    profile.samples += 1;
    profile.record_ms += one.record_ms;
    profile.replays += one.replays;
    work.host_waits += one.work.host_waits;
    work.dispatches += one.work.dispatches;
    work.barriers += one.work.barriers;
    profile.peak_device_bytes = std::max(profile.peak_device_bytes, one.peak_device_bytes);
  }
  for (const auto& [stage, ms] : model::stage_times(profile)) state.counters[stage + " ms"] = ms;
  state.counters["peak MiB"] = profile.peak_device_bytes / double(1 << 20);
  state.counters["recording ms"] = profile.samples ? profile.record_ms / profile.samples : 0;
  state.counters["replayed"] = profile.replays;  // samples that ran the kept command buffer (FLOW4D_REUSE_COMMANDS)
  const double per =
      profile.samples ? 1.0 / profile.samples : 0;  // after a warm-up: 1 wait unless FLOW4D_GUESS_SIZES=0
  state.counters["host waits"] = double(work.host_waits) * per;
  state.counters["dispatches"] = double(work.dispatches) * per;
  state.counters["barriers"] = double(work.barriers) * per;
  set_counters(state, s, sites);
  double network_ms = 0;
  for (const auto& [stage, ms] : model::stage_times(profile))
    if (stage == model::kStageNetwork) network_ms = ms;
  state.counters["network GFLOP/s"] = network_ms > 0 ? s.flops * 1e-9 / (network_ms * 1e-3) : 0;
}
// Host-clock time per stage (the executor's StageTimer), averaged over the iterations after an untimed
// first sample, and the network's and the whole sample's rate over the real GFLOP; labelled with the conv
// kernels that ran.
void run_cpu(benchmark::State& state, const Sample& s) {
  uint32_t sites = 0;
  std::map<std::string, double> stage_ms;
  const cpu::StageTimer timer = [&](const std::string& stage, const std::string&, double ms) { stage_ms[stage] += ms; };
  cpu::run_flow4d_cpu(s.graph, s.input, false);  // warm-up: a first sample's fresh pages are not the executor's speed
  for (auto _ : state) sites = cpu::run_flow4d_cpu(s.graph, s.input, false, timer).sites;
  set_counters(state, s, sites);
  const double per = 1.0 / double(std::max<benchmark::IterationCount>(state.iterations(), 1));
  double total_ms = 0;
  for (const auto& [stage, ms] : stage_ms) {
    state.counters[stage + " ms"] = ms * per;
    total_ms += ms * per;
  }
  const double network_ms = stage_ms[model::kStageNetwork] * per;
  state.counters["network GFLOP/s"] = network_ms > 0 ? s.flops * 1e-9 / (network_ms * 1e-3) : 0;
  state.counters["end-to-end GFLOP/s"] = total_ms > 0 ? s.flops * 1e-9 / (total_ms * 1e-3) : 0;
  // The process's high-water mark: this benchmark's peak only when it runs alone (--benchmark_filter).
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  state.counters["peak RSS MiB (process)"] = double(usage.ru_maxrss) / 1024.0;
  state.SetLabel(std::string(cpu::cpu_kernels_name(cpu::cpu_kernels())) + " kernels");
}

void run_optional(benchmark::State& state, const Sample* s, void (*run)(benchmark::State&, const Sample&)) {
  if (s)
    run(state, *s);
  else
    state.SkipWithError(
        "optional data absent: the AV2 sample under FLOW4D_SHARED_DIR/data/av2_sample (docs/metrics.md)");
}

void BM_Flow4DVulkan(benchmark::State& state) { run_vulkan(state, sample()); }
void BM_Flow4DCpu(benchmark::State& state) { run_cpu(state, sample()); }
void BM_DeltaFlowVulkan(benchmark::State& state) { run_vulkan(state, deltaflow_sample()); }
void BM_DeltaFlowCpu(benchmark::State& state) { run_cpu(state, deltaflow_sample()); }
void BM_Flow4DVulkanAv2(benchmark::State& state) { run_optional(state, av2_sample(), run_vulkan); }
void BM_Flow4DCpuAv2(benchmark::State& state) { run_optional(state, av2_sample(), run_cpu); }
void BM_DeltaFlowVulkanAv2(benchmark::State& state) { run_optional(state, deltaflow_av2_sample(), run_vulkan); }
void BM_DeltaFlowCpuAv2(benchmark::State& state) { run_optional(state, deltaflow_av2_sample(), run_cpu); }
void BM_Flow4DVulkanLargeFrames(benchmark::State& state) {
  run_vulkan(state, large_sample());
  state.counters["binding limit MiB"] = context().limits().max_storage_buffer_range / double(1 << 20);
}
void BM_Flow4DCpuLargeFrames(benchmark::State& state) { run_cpu(state, large_sample()); }
BENCHMARK(BM_Flow4DVulkan)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_Flow4DCpu)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_DeltaFlowVulkan)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_DeltaFlowCpu)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_Flow4DVulkanAv2)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_Flow4DCpuAv2)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_DeltaFlowVulkanAv2)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_DeltaFlowCpuAv2)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_Flow4DVulkanLargeFrames)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_Flow4DCpuLargeFrames)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace
}  // namespace flow4d::bench
