// One training step of Flow4D on the CPU (train/): geometry (voxels and maps), the forward in
// training mode, the backward to every parameter, and the conversion to checkpoint keys, on a tiny
// generated window and on an AV2-scale one (2 frames, as bench/model_bench.cpp's sample), with the
// inference forward of the CPU executor beside it for the "backward within 3x of forward".
#include <benchmark/benchmark.h>

#include <chrono>

#include "cpu/network.h"
#include "train/network.h"
#include "model/weights.h"
#include "synth/lidar_scene.h"

namespace flow4d::bench {
namespace {

namespace tr = train;

model::ModelInput two_frame_input(const synth::SceneOptions& o) {
  const auto frames = synth::make_scene(o);
  model::ModelConfig cfg;
  cfg.voxels.frames = 2;
  const std::vector<model::LogFrame> window = {{frames[0].lidar, frames[0].ground_mask, frames[0].pose},
                                               {frames[1].lidar, frames[1].ground_mask, frames[1].pose}};
  return model::prepare_input(window, cfg);
}

void run_step(benchmark::State& state, const model::ModelInput& input) {
  model::ModelConfig cfg;
  cfg.voxels.frames = 2;
  tr::TrainableFlow4D<float> net(cfg, model::random_flow4d_weights(6));
  const model::ModelGraph inference = model::build_flow4d_graph(cfg, net.export_weights());
  using clock = std::chrono::steady_clock;
  double geometry = 0, forward = 0, backward = 0, keys = 0, infer = 0;
  auto s = [](clock::time_point a, clock::time_point b) { return std::chrono::duration<double>(b - a).count(); };
  for (auto _ : state) {
    const auto t0 = clock::now();
    tr::SampleGeometry g = tr::prepare_sample(net.graph(), input);
    const auto t1 = clock::now();
    tr::Flow4DCache<float> cache;
    const tr::Rows<float> r = net.forward(std::move(g), cache, tr::Mode::Train);
    const auto t2 = clock::now();
    const tr::Flow4DParams<float> grads = net.gradients(cache, tr::Rows<float>::Ones(r.rows(), 3));
    const auto t3 = clock::now();
    benchmark::DoNotOptimize(tr::to_checkpoint(net.graph(), grads));
    const auto t4 = clock::now();
    benchmark::DoNotOptimize(cpu::run_flow4d_cpu(inference, input));
    const auto t5 = clock::now();
    geometry += s(t0, t1), forward += s(t1, t2), backward += s(t2, t3), keys += s(t3, t4), infer += s(t4, t5);
    state.SetIterationTime(s(t0, t4));
  }
  const double n = double(state.iterations());
  state.counters["geometry ms"] = 1e3 * geometry / n;
  state.counters["forward ms"] = 1e3 * forward / n;
  state.counters["backward ms"] = 1e3 * backward / n;
  state.counters["to keys ms"] = 1e3 * keys / n;
  state.counters["inference ms"] = 1e3 * infer / n;
  state.counters["backward/forward"] = backward / forward;
  state.counters["steps/s"] = n / (geometry + forward + backward + keys);
}

void BM_TrainStepTiny(benchmark::State& state) {
  static const model::ModelInput input = [] {
    synth::SceneOptions o = synth::SceneOptions::tiny();
    o.frames = 2;
    return two_frame_input(o);
  }();
  run_step(state, input);
}
void BM_TrainStepAv2Scale(benchmark::State& state) {
  static const model::ModelInput input = [] {
    synth::SceneOptions o = synth::SceneOptions::av2();
    o.frames = 2;
    o.max_range = 75.0f;
    return two_frame_input(o);
  }();
  run_step(state, input);
}
BENCHMARK(BM_TrainStepTiny)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_TrainStepAv2Scale)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(2);

}  // namespace
}  // namespace flow4d::bench
