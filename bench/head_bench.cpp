// The point head at Argoverse scale (pc0 of 5 sweeps of ~100 k points): the fused one-pass shader against
// the same head as separate row ops (the path for site counts one binding cannot hold), and the CPU
// reference; and the fused VFE of the five sweeps. GPU times from timestamps.
#include <benchmark/benchmark.h>

#include "bench/bench_context.h"
#include "bench/scene.h"
#include "host_ref/point_features.h"
#include "host_ref/point_head.h"
#include "ops/point_head.h"
#include "ops/rows.h"
#include "ops/vfe.h"

namespace flow4d::bench {
namespace {

struct HeadScene {
  std::vector<io::FrameData> sweeps = lidar_frames(5, 64, 1700, 7);
  std::vector<core::FramePoints> frames;
  core::VoxelSpec spec;
  uint32_t first = 0, n = 0;  // pc0: the fourth of five frames
  core::RowMatrix vfe_w = core::RowMatrix::Random(9, 16), w1 = core::RowMatrix::Random(32, 32),
                  w2 = core::RowMatrix::Random(32, 3);
  std::vector<float> vfe_b = std::vector<float>(16, 0.1f), b1 = std::vector<float>(32, 0.1f),
                     b2 = std::vector<float>(3, 0.0f);
  HeadScene() {
    spec.frames = 5;
    for (uint32_t t = 0; t < 5; ++t) frames.push_back({sweeps[t].lidar, core::Transform::identity(), t});
    for (uint32_t t = 0; t < 3; ++t) first += uint32_t(sweeps[t].lidar.size() / 3);
    n = uint32_t(sweeps[3].lidar.size() / 3);
  }
  ref::HeadWeights head() const { return {w1, b1, w2, b2}; }
};
const HeadScene& scene() {
  static const HeadScene s;
  return s;
}

uint64_t gpu_ns(const vk::Sequence& seq, const char* stage) {
  uint64_t ns = 0;
  for (const auto& t : seq.timings())
    if (t.stage == stage) ns += t.ns();
  return ns;
}

// GPU time of what `record` records under `stage`, per iteration, after one untimed run (llvmpipe compiles a
// pipeline at its first dispatch).
template <class Record>
void time_recorded(benchmark::State& state, const Record& record, const char* stage) {
  {
    vk::Sequence warm(context());
    record(warm);
    warm.run();
  }
  for (auto _ : state) {
    vk::Sequence seq(context());
    record(seq);
    seq.run();
    state.SetIterationTime(gpu_ns(seq, stage) * 1e-9);
  }
}

// Arg 0: the fused shader; 1: separate row ops.
void BM_PointHeadVulkan(benchmark::State& state) {
  const HeadScene& s = scene();
  vk::Context& ctx = context();
  vk::Sequence vox_seq(ctx);
  const ops::DeviceVoxelization v = ops::voxelize(vox_seq, s.frames, s.spec);
  auto voxel_features = ops::upload_rows(ctx, core::RowMatrix::Random(v.n_sites, 16));
  auto packed = ops::pack_head_weights(ctx, s.vfe_w, s.vfe_b, s.head());
  auto vfe_w = ops::upload_rows(ctx, s.vfe_w), w1 = ops::upload_rows(ctx, s.w1), w2 = ops::upload_rows(ctx, s.w2);
  vk::Buffer vfe_b(ctx, 64), b1(ctx, 128), b2(ctx, 12), residual(ctx, uint64_t(s.n) * 12), site(ctx, uint64_t(s.n) * 4);
  vfe_b.upload(s.vfe_b);
  b1.upload(s.b1);
  b2.upload(s.b2);
  const bool fused = state.range(0) == 0;
  auto record = [&](vk::Sequence& seq) {
    seq.set_stage("head");
    if (fused)
      ops::point_head(seq, v, s.spec, *packed, *voxel_features, s.first, s.n, {residual, site});
    else
      ops::point_head_rows(seq, v, s.spec, {*vfe_w, vfe_b, *w1, b1, *w2, b2}, *voxel_features, s.first, s.n,
                           {residual, site});
  };
  time_recorded(state, record, "head");
  state.SetLabel(std::string(fused ? "fused, " : "row ops, ") + std::to_string(s.n) + " points");
}
BENCHMARK(BM_PointHeadVulkan)->Arg(0)->Arg(1)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(3);

// The fused VFE (features, Linear + ReLU, mean per site) of all five sweeps; arg: channels per invocation.
void BM_VoxelFeaturesVulkan(benchmark::State& state) {
  const HeadScene& s = scene();
  vk::Context& ctx = context();
  vk::Sequence vox_seq(ctx);
  const ops::DeviceVoxelization v = ops::voxelize(vox_seq, s.frames, s.spec);
  auto vfe_w = ops::upload_rows(ctx, s.vfe_w);
  vk::Buffer vfe_b(ctx, 64), out(ctx, uint64_t(v.n_sites) * 64);
  vfe_b.upload(s.vfe_b);
  auto record = [&](vk::Sequence& seq) {
    seq.set_stage("vfe");
    ops::voxel_features(seq, v, s.spec, *vfe_w, vfe_b, 16, out, uint32_t(state.range(0)));
  };
  time_recorded(state, record, "vfe");
  state.SetLabel(std::to_string(v.n_points) + " points, " + std::to_string(v.n_sites) + " sites, " +
                 std::to_string(state.range(0)) + " channels an invocation");
}
BENCHMARK(BM_VoxelFeaturesVulkan)
    ->Arg(1)
    ->Arg(2)
    ->Arg(4)
    ->Arg(8)
    ->Arg(16)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);

void BM_PointHeadCpu(benchmark::State& state) {
  const HeadScene& s = scene();
  const ref::Voxelization v = ref::voxelize(s.frames, s.spec);
  const core::RowMatrix voxel_features = core::RowMatrix::Random(Eigen::Index(v.sites.size()), 16);
  const std::span<const int32_t> site(v.point_site.data() + s.first, s.n);
  // The CPU executor computes every point's VFE features once, for the voxel means; its head starts from them.
  const core::RowMatrix features =
      ref::linear_rows(ref::vfe_features(v, s.spec), s.vfe_w, {s.vfe_b.data(), core::Activation::ReLU})
          .middleRows(s.first, s.n);
  for (auto _ : state)
    benchmark::DoNotOptimize(ref::point_head(features, site, voxel_features, s.head()).residual.data());
  state.SetLabel(std::to_string(s.n) + " points");
}
BENCHMARK(BM_PointHeadCpu)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace
}  // namespace flow4d::bench
