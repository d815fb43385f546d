// The sparse engine on an Argoverse-scale LiDAR-like input (5 sweeps, ~100 k points each, ~300 k level-1
// sites): voxelization, hash build, each kernel-map type and the conv at Flow4D's shapes, on Vulkan (GPU
// time from timestamps) and on the CPU reference. GFLOP/s count real (input, output) pairs only.
#include <benchmark/benchmark.h>

#include <memory>
#include <string>
#include <unordered_map>

#include "bench/bench_context.h"
#include "bench/scene.h"
#include "host_ref/conv_tiles.h"
#include "cpu/heap_reuse.h"
#include "host_ref/kernel_map.h"
#include "cpu/kernel_map.h"
#include "cpu/row_gemm.h"
#include "host_ref/sparse_conv.h"
#include "cpu/voxelize.h"
#include "ops/conv_order.h"
#include "ops/hash_table.h"
#include "ops/kernel_map.h"
#include "ops/sparse_conv.h"
#include "ops/voxelize.h"
#include "sparse/site_set.h"

namespace flow4d::bench {
namespace {

// Argoverse-scale sweeps (5 x ~100 k points, 64 beams) for voxelization; for maps and convs, two generated
// streets overlaid (5 sweeps of 512 x 2500 rays each): ~324 k level-1 sites, the stress case (the real
// AV2 sample has ~21 k voxels per sweep after ground removal, so ~105 k for five).
const std::vector<io::FrameData>& sweeps() {
  static const auto s = lidar_frames(5, 64, 1700, 7);
  return s;
}
const std::vector<core::SiteSet>& levels() {
  static const std::vector<core::SiteSet> l = scene_levels(merged_lidar_frames(5, 512, 2500, {7, 8}));
  return l;
}

std::vector<core::FramePoints> frame_inputs() {
  std::vector<core::FramePoints> f;
  for (size_t t = 0; t < sweeps().size(); ++t)
    f.push_back({sweeps()[t].lidar, core::Transform::identity(), uint32_t(t)});
  return f;
}

core::VoxelSpec sweep_spec() {
  core::VoxelSpec spec;
  spec.frames = uint32_t(sweeps().size());
  return spec;
}

std::shared_ptr<vk::Buffer> upload_keys(const core::SiteSet& s) {
  auto b = std::make_shared<vk::Buffer>(context(), s.size() * 4);
  b->upload(s.keys);
  return b;
}

core::RowMatrix random_rows(Eigen::Index n, Eigen::Index c) { return core::RowMatrix::Random(n, c); }

// Milliseconds per iteration in each op, as counters named by the op's dispatches: where the stage's time goes.
void add_op_times(benchmark::State& state, const vk::Sequence& seq) {
  for (const auto& t : seq.timings()) {
    auto& c = state.counters[t.name.empty() ? std::string("other") : t.name];
    c = benchmark::Counter(c.value + t.ns() * 1e-6 / double(state.max_iterations));
  }
}

// Arg 0: the bitmap path (what these frames take by default); 1: the sort path.
void BM_VoxelizeVulkan(benchmark::State& state) {
  const auto frames = frame_inputs();
  size_t points = 0;
  for (const auto& f : frames) points += f.xyz.size() / 3;
  const ops::VoxelizePath path = state.range(0) == 0 ? ops::VoxelizePath::bitmap : ops::VoxelizePath::sort;
  {
    vk::Sequence warm_up(context());  // llvmpipe compiles a pipeline at its first dispatch: not timed
    ops::voxelize(warm_up, frames, sweep_spec(), 0, path);
  }
  for (auto _ : state) {
    vk::Sequence seq(context());
    const auto v = ops::voxelize(seq, frames, sweep_spec(), 0, path);
    state.SetIterationTime(gpu_ns(seq) * 1e-9);
    add_op_times(state, seq);
    state.counters["sites"] = v.n_sites;
  }
  state.counters["points/s"] = benchmark::Counter(double(points) * state.iterations(), benchmark::Counter::kIsRate);
  state.SetLabel(state.range(0) == 0 ? "bitmap" : "sort");
}
BENCHMARK(BM_VoxelizeVulkan)->Arg(0)->Arg(1)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(3);

// Arg 0: the definition (ref::voxelize, a sort); 1: the CPU executor's (cpu::voxelize_fast, a bitmap).
void BM_VoxelizeCpu(benchmark::State& state) {
  const auto frames = frame_inputs();
  size_t points = 0;
  for (const auto& f : frames) points += f.xyz.size() / 3;
  const bool fast = state.range(0) == 1;
  cpu::keep_freed_memory_for_reuse();  // as the CPU executor does: fresh pages would be timed, not the builder
  for (auto _ : state)
    benchmark::DoNotOptimize(fast ? cpu::voxelize_fast(frames, sweep_spec()) : ref::voxelize(frames, sweep_spec()));
  state.counters["points/s"] = benchmark::Counter(double(points) * state.iterations(), benchmark::Counter::kIsRate);
  state.SetLabel(fast ? "executor's builder" : "definition");
}
BENCHMARK(BM_VoxelizeCpu)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_HashBuildVulkan(benchmark::State& state) {
  const core::SiteSet& s = levels()[0];
  auto keys = upload_keys(s);
  for (auto _ : state) {
    vk::Sequence seq(context());
    auto table = ops::build_hash(seq, *keys, uint32_t(s.size()));
    seq.run();
    state.SetIterationTime(gpu_ns(seq) * 1e-9);
  }
  state.counters["sites/s"] = benchmark::Counter(double(s.size()) * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_HashBuildVulkan)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(5);

void BM_HashBuildCpu(benchmark::State& state) {
  const core::SiteSet& s = levels()[0];
  for (auto _ : state) {
    std::unordered_map<uint32_t, int32_t> m;
    m.reserve(s.size() * 2);
    for (size_t i = 0; i < s.size(); ++i) m.emplace(s.keys[i], int32_t(i));
    benchmark::DoNotOptimize(m);
  }
  state.counters["sites/s"] = benchmark::Counter(double(s.size()) * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_HashBuildCpu)->Unit(benchmark::kMillisecond)->Iterations(5);

// Map kinds: 0 submanifold (3,3,3,1), 1 submanifold (1,1,1,3), 2 submanifold (3,3,3,3), 3 pooling (2,2,2,1),
// 4 pooling (2,2,1,1), 5 inverse (2,2,2,1). Level from the second argument.
const core::KernelShape kKernels[] = {{{3, 3, 3, 1}}, {{1, 1, 1, 3}}, {{3, 3, 3, 3}},
                                      {{2, 2, 2, 1}}, {{2, 2, 1, 1}}, {{2, 2, 2, 1}}};

// One map build of `kind` on `s`, recorded and run; the sequence holds only the map's own dispatches.
void build_map(vk::Sequence& seq, const core::SiteSet& s, int kind) {
  sparse::SiteSet sites(s.grid, uint32_t(s.size()), upload_keys(s));
  if (kind <= 2) {
    sites.hash(seq);
    seq.run();
    seq.clear_timings();  // the hash build is measured on its own
    sites.submanifold(seq, kKernels[kind]);
  } else if (kind <= 4) {
    sites.downsample(seq, kKernels[kind]);
  } else {
    sites.downsample(seq, kKernels[kind]);
    seq.run();
    seq.clear_timings();
    sites.inverse(seq, kKernels[kind]);
  }
  seq.run();
}

void BM_KernelMapVulkan(benchmark::State& state) {
  const int kind = int(state.range(0));
  const core::SiteSet& s = levels()[state.range(1)];
  {
    vk::Sequence warm_up(context());  // llvmpipe compiles a pipeline at its first dispatch: not timed
    build_map(warm_up, s, kind);
  }
  for (auto _ : state) {
    vk::Sequence seq(context());
    build_map(seq, s, kind);
    state.SetIterationTime(gpu_ns(seq) * 1e-9);
    add_op_times(state, seq);
  }
  state.SetLabel(kKernels[kind].str() + (kind <= 2 ? " submanifold" : kind <= 4 ? " pooling" : " inverse"));
  state.counters["sites/s"] = benchmark::Counter(double(s.size()) * state.iterations(), benchmark::Counter::kIsRate);
}

void BM_KernelMapCpu(benchmark::State& state) {
  const int kind = int(state.range(0));
  const core::SiteSet& s = levels()[state.range(1)];
  const ref::Downsample d = ref::downsample(s, kKernels[kind]);
  cpu::keep_freed_memory_for_reuse();  // as the CPU executor does
  for (auto _ : state) {
    if (kind <= 2)
      benchmark::DoNotOptimize(cpu::submanifold_map_fast(s, kKernels[kind]));  // the CPU executor's builder
    else if (kind <= 4)
      benchmark::DoNotOptimize(cpu::downsample_fast(s, kKernels[kind]));  // the executor's too
    else
      benchmark::DoNotOptimize(ref::inverse_map(d));
  }
  state.SetLabel(kKernels[kind].str() + (kind <= 2 ? " submanifold" : kind <= 4 ? " pooling" : " inverse"));
  state.counters["sites/s"] = benchmark::Counter(double(s.size()) * state.iterations(), benchmark::Counter::kIsRate);
}

void MapArgs(benchmark::internal::Benchmark* b) {
  for (int kind = 0; kind < 6; ++kind) b->Args({kind, 0});
  b->Args({0, 2});
}
BENCHMARK(BM_KernelMapVulkan)->Apply(MapArgs)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_KernelMapCpu)->Apply(MapArgs)->Unit(benchmark::kMillisecond)->Iterations(2);

// Conv configurations: (level, cin, cout, kernel kind as above; 6 = identity 1x1x1x1).
struct ConvCase {
  const core::SiteSet* sites;
  core::KernelMap map;  // empty for identity
  bool identity;
  uint32_t n_out;
};
ConvCase conv_case(int level, int kind) {
  ConvCase c{&levels()[level], {}, kind == 6, uint32_t(levels()[level].size())};
  if (kind <= 2)
    c.map = ref::submanifold_map(levels()[level], kKernels[kind]);
  else if (kind <= 4)
    c.map = ref::downsample(levels()[level], kKernels[kind]).map;
  else if (kind == 5)
    c.map = ref::inverse_map(ref::downsample(levels()[level], kKernels[kind]));
  if (!c.identity) c.n_out = c.map.n_out;
  return c;
}

uint64_t case_flops(const ConvCase& c, uint32_t cin, uint32_t cout) {
  return c.identity ? 2ull * c.n_out * cin * cout : ops::conv_flops(c.map, cin, cout);
}

// The device's default variant (FLOW4D_CONV_VARIANT=NAME picks another, so one variant can be read
// against another on the same shapes).
ops::ConvVariant bench_variant() { return ops::default_conv_variant(context()); }

void BM_ConvVulkan(benchmark::State& state) {
  const int level = int(state.range(0)), kind = int(state.range(3));
  const uint32_t cin = uint32_t(state.range(1)), cout = uint32_t(state.range(2));
  const ConvCase c = conv_case(level, kind);
  const uint32_t K = c.identity ? 1 : c.map.K;
  const uint32_t n_in =
      kind == 5 ? uint32_t(levels()[level].size()) : uint32_t(c.sites->size());  // inverse reads the coarse level
  const uint32_t rows_in = kind == 5 ? uint32_t(ref::downsample(levels()[level], kKernels[5]).out.size()) : n_in;
  const core::RowMatrix x = random_rows(rows_in, cin), w = random_rows(K * cin, cout);
  vk::Buffer xb(context(), x.size() * 4ull), wb(context(), w.size() * 4ull), y(context(), uint64_t(c.n_out) * cout * 4);
  xb.upload(x.data(), x.size() * 4ull);
  wb.upload(w.data(), w.size() * 4ull);
  ops::DeviceKernelMap map;
  if (!c.identity) {
    map.n_out = c.map.n_out;
    map.K = c.map.K;
    map.table = std::make_unique<vk::Buffer>(context(), c.map.table.size() * 4);
    map.table->upload(c.map.table);
  }
  const ops::ConvTerm term{&xb, cin, c.identity ? nullptr : &map, &wb};
  vk::Sequence seq(context());
  const bool sorted = state.range(4) && !c.identity;
  if (sorted) ops::order_rows(seq, map);  // built with the map, not part of the conv's time
  const ops::ConvVariant variant = bench_variant();
  ops::sparse_conv(seq, {&term, 1}, c.n_out, cout, {}, y, variant);  // warm-up: pipeline compilation
  seq.run();
  seq.clear_timings();
  for (auto _ : state) {
    ops::sparse_conv(seq, {&term, 1}, c.n_out, cout, {}, y, variant);
    seq.run();
    state.SetIterationTime(gpu_ns(seq) * 1e-9);
    seq.clear_timings();
  }
  const uint64_t flops = case_flops(c, cin, cout);
  state.counters["GFLOP/s"] =
      benchmark::Counter(double(flops) * state.iterations() * 1e-9, benchmark::Counter::kIsRate);
  state.counters["sites/s"] = benchmark::Counter(double(c.n_out) * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["GFLOP"] = double(flops) * 1e-9;
  state.SetLabel("L" + std::to_string(level + 1) + " " + std::to_string(c.n_out) + " sites, " +
                 (c.identity ? "1x1x1x1" : kKernels[kind].str()) + (sorted ? ", rows in mask order" : "") + ", " +
                 variant.name());
  if (!c.identity) {
    uint64_t issued = 0;
    for (const ref::OffsetGroup& g : ref::offset_groups(c.map.K))
      issued += ref::issued_pairs(c.map, g, sorted ? ref::conv_row_order(c.map, g) : std::vector<uint32_t>{},
                                  ops::conv_skip_rows(variant, cout, context().info().subgroup_size));
    state.counters["issued/real"] = double(issued) / double(ref::real_pairs(c.map));
  }
}

void BM_ConvCpu(benchmark::State& state) {
  const int level = int(state.range(0)), kind = int(state.range(3));
  const uint32_t cin = uint32_t(state.range(1)), cout = uint32_t(state.range(2));
  const ConvCase c = conv_case(level, kind);
  const uint32_t rows_in =
      kind == 5 ? uint32_t(ref::downsample(levels()[level], kKernels[5]).out.size()) : uint32_t(c.sites->size());
  const core::RowMatrix x = random_rows(rows_in, cin);
  core::ConvWeights w(c.identity ? 1 : c.map.K, cin, cout);
  w.w = random_rows(w.K * cin, cout);
  const ref::ConvTerm term{&x, c.identity ? nullptr : &c.map, &w};
  for (auto _ : state) benchmark::DoNotOptimize(ref::sparse_conv({&term, 1}));
  const uint64_t flops = case_flops(c, cin, cout);
  state.counters["GFLOP/s"] =
      benchmark::Counter(double(flops) * state.iterations() * 1e-9, benchmark::Counter::kIsRate);
  state.counters["sites/s"] = benchmark::Counter(double(c.n_out) * state.iterations(), benchmark::Counter::kIsRate);
  state.SetLabel("L" + std::to_string(level + 1) + " " + std::to_string(c.n_out) + " sites, " +
                 (c.identity ? "1x1x1x1" : kKernels[kind].str()));
}

// Flow4D's conv shapes at the level where each occurs, plus the 64 -> 64 stress case on level 1.
constexpr int64_t kConvCases[][4] = {{0, 16, 16, 0}, {0, 16, 16, 1}, {0, 48, 16, 6}, {0, 32, 32, 3},  {1, 32, 32, 0},
                                     {1, 96, 32, 6}, {2, 64, 64, 0}, {2, 64, 64, 1}, {2, 192, 64, 6}, {3, 64, 64, 0},
                                     {3, 64, 64, 4}, {4, 64, 64, 0}, {0, 64, 32, 5}, {1, 128, 64, 0}, {0, 64, 64, 0}};
void ConvArgs(benchmark::internal::Benchmark* b) {
  for (const auto& c : kConvCases) b->Args({c[0], c[1], c[2], c[3]});
}
// The Vulkan conv in both row orders (fifth argument: 0 natural, 1 offset-mask order, ops/conv_order.h).
void ConvOrderArgs(benchmark::internal::Benchmark* b) {
  for (const auto& c : kConvCases)
    for (int64_t order : {0, 1})
      if (order == 0 || c[3] != 6) b->Args({c[0], c[1], c[2], c[3], order});
}
BENCHMARK(BM_ConvVulkan)->Apply(ConvOrderArgs)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_ConvCpu)->Apply(ConvArgs)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(3);

// Dense GEMM baselines on the same machine: rows x cin times cin x cout. Vulkan runs the conv shader with the
// identity map (no gather), Eigen a plain product.
// Rows: a level's site count for arg 0 in 0..4, else -arg rows.
uint32_t gemm_rows(int64_t arg) { return arg >= 0 ? uint32_t(levels()[arg].size()) : uint32_t(-arg); }

// The shapes every dense GEMM baseline runs (rows as gemm_rows reads them, cin, cout): three levels'
// sizes, then fixed row counts.
void DenseGemmArgs(benchmark::internal::Benchmark* b) {
  for (const auto& a : std::vector<std::vector<int64_t>>{
           {0, 16, 16}, {1, 32, 32}, {0, 64, 64}, {2, 64, 64}, {-65536, 64, 64}, {-32768, 576, 64}, {-16384, 1728, 64}})
    b->Args(a);
}

void BM_DenseGemmVulkan(benchmark::State& state) {
  const uint32_t n = gemm_rows(state.range(0)), cin = uint32_t(state.range(1)), cout = uint32_t(state.range(2));
  const core::RowMatrix x = random_rows(n, cin), w = random_rows(cin, cout);
  vk::Buffer xb(context(), x.size() * 4ull), wb(context(), w.size() * 4ull), y(context(), uint64_t(n) * cout * 4);
  xb.upload(x.data(), x.size() * 4ull);
  wb.upload(w.data(), w.size() * 4ull);
  const ops::ConvTerm term{&xb, cin, nullptr, &wb};
  vk::Sequence seq(context());
  const ops::ConvVariant variant = bench_variant();
  ops::sparse_conv(seq, {&term, 1}, n, cout, {}, y, variant);
  seq.run();
  seq.clear_timings();
  for (auto _ : state) {
    ops::sparse_conv(seq, {&term, 1}, n, cout, {}, y, variant);
    seq.run();
    state.SetIterationTime(gpu_ns(seq) * 1e-9);
    seq.clear_timings();
  }
  state.counters["GFLOP/s"] =
      benchmark::Counter(2.0 * n * cin * cout * state.iterations() * 1e-9, benchmark::Counter::kIsRate);
  state.SetLabel(std::to_string(n) + " rows, " + variant.name());
}
// The first rows repeat the sparse cases' shapes (level-1 16 -> 16, level-2 32 -> 32, 64 -> 64 on levels 1
// and 3) so each conv can be read against dense GEMM of the same shape.
BENCHMARK(BM_DenseGemmVulkan)->Apply(DenseGemmArgs)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(3);

// A 1x1 conv over the concatenation of `terms` inputs (the STDB fusion convs: 3 or 4) against the same
// FLOPs in one input: what computing y = sum_j x_j W_j term by term (each pass re-reading y) costs.
void BM_FusionConvVulkan(benchmark::State& state) {
  const uint32_t n = uint32_t(state.range(0)), terms = uint32_t(state.range(1)), cin = uint32_t(state.range(2)),
                 cout = uint32_t(state.range(3));
  std::vector<std::unique_ptr<vk::Buffer>> xs, ws;
  std::vector<ops::ConvTerm> list;
  for (uint32_t t = 0; t < terms; ++t) {
    const core::RowMatrix x = random_rows(n, cin / terms), w = random_rows(cin / terms, cout);
    xs.push_back(std::make_unique<vk::Buffer>(context(), x.size() * 4ull));
    ws.push_back(std::make_unique<vk::Buffer>(context(), w.size() * 4ull));
    xs.back()->upload(x.data(), x.size() * 4ull);
    ws.back()->upload(w.data(), w.size() * 4ull);
    list.push_back({xs.back().get(), cin / terms, nullptr, ws.back().get()});
  }
  vk::Buffer y(context(), uint64_t(n) * cout * 4);
  vk::Sequence seq(context());
  const ops::ConvVariant variant = bench_variant();
  ops::sparse_conv(seq, list, n, cout, {}, y, variant);
  seq.run();
  seq.clear_timings();
  for (auto _ : state) {
    ops::sparse_conv(seq, list, n, cout, {}, y, variant);
    seq.run();
    state.SetIterationTime(gpu_ns(seq) * 1e-9);
    seq.clear_timings();
  }
  state.counters["GFLOP/s"] =
      benchmark::Counter(2.0 * n * cin * cout * state.iterations() * 1e-9, benchmark::Counter::kIsRate);
  state.SetLabel(std::to_string(terms) + " x " + std::to_string(cin / terms) + " -> " + std::to_string(cout));
}
BENCHMARK(BM_FusionConvVulkan)
    ->Args({65536, 1, 192, 64})
    ->Args({65536, 3, 192, 64})
    ->Args({103773, 1, 48, 16})
    ->Args({103773, 3, 48, 16})
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);

// The same fusion convs on the CPU executor (its processor's kernels).
void BM_FusionConvCpu(benchmark::State& state) {
  const uint32_t n = uint32_t(state.range(0)), terms = uint32_t(state.range(1)), cin = uint32_t(state.range(2)),
                 cout = uint32_t(state.range(3));
  std::vector<core::RowMatrix> xs;
  std::vector<core::ConvWeights> ws;
  for (uint32_t t = 0; t < terms; ++t) {
    xs.push_back(random_rows(n, cin / terms));
    ws.emplace_back(1, cin / terms, cout);
    ws.back().w = random_rows(cin / terms, cout);
  }
  std::vector<ref::ConvTerm> list;
  for (uint32_t t = 0; t < terms; ++t) list.push_back({&xs[t], nullptr, &ws[t]});
  for (auto _ : state) benchmark::DoNotOptimize(ref::sparse_conv(list));
  state.counters["GFLOP/s"] =
      benchmark::Counter(2.0 * n * cin * cout * state.iterations() * 1e-9, benchmark::Counter::kIsRate);
  state.SetLabel(std::to_string(terms) + " x " + std::to_string(cin / terms) + " -> " + std::to_string(cout) + ", " +
                 cpu::cpu_kernels_name(cpu::cpu_kernels()));
}
BENCHMARK(BM_FusionConvCpu)
    ->Args({65536, 1, 192, 64})
    ->Args({65536, 3, 192, 64})
    ->Args({103773, 1, 48, 16})
    ->Args({103773, 3, 48, 16})
    ->Args({103773, 3, 48, 32})
    ->Args({43290, 3, 96, 64})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

void BM_DenseGemmEigen(benchmark::State& state) {
  const Eigen::Index n = gemm_rows(state.range(0)), cin = state.range(1), cout = state.range(2);
  const core::RowMatrix x = random_rows(n, cin), w = random_rows(cin, cout);
  core::RowMatrix y(n, cout);
  for (auto _ : state) {
    y.noalias() = x * w;
    benchmark::DoNotOptimize(y.data());
  }
  state.counters["GFLOP/s"] =
      benchmark::Counter(2.0 * n * cin * cout * state.iterations() * 1e-9, benchmark::Counter::kIsRate);
  state.SetLabel(std::to_string(n) + " rows");
}
BENCHMARK(BM_DenseGemmEigen)->Apply(DenseGemmArgs)->UseRealTime()->Unit(benchmark::kMillisecond);

// The CPU executor's own product on the same dense shapes (cpu/row_gemm.h, AVX2 with FMA where the
// processor has it), split into blocks of 1,024 rows over the cores as sparse_conv splits a conv: the
// other "best dense GEMM" the executor's end-to-end throughput is compared with.
void BM_DenseGemmRows(benchmark::State& state) {
  if (!cpu::avx2_fma_available()) {
    state.SkipWithError("this processor has no AVX2 with FMA");
    return;
  }
  const Eigen::Index n = gemm_rows(state.range(0)), cin = state.range(1), cout = state.range(2);
  const core::RowMatrix x = random_rows(n, cin), w = random_rows(cin, cout);
  core::RowMatrix y(n, cout);
  std::vector<const float*> a(static_cast<size_t>(n));
  std::vector<float*> c(static_cast<size_t>(n));
  for (Eigen::Index r = 0; r < n; ++r) a[size_t(r)] = x.row(r).data(), c[size_t(r)] = y.row(r).data();
  constexpr Eigen::Index kBlock = 1024;
  for (auto _ : state) {
    y.setZero();
#pragma omp parallel for schedule(dynamic)
    for (Eigen::Index b = 0; b < (n + kBlock - 1) / kBlock; ++b) {
      const Eigen::Index first = b * kBlock, rows = std::min(kBlock, n - first);
      cpu::row_gemm_avx2(a.data() + first, c.data() + first, size_t(rows), w.data(), int(cin), int(cout));
    }
    benchmark::DoNotOptimize(y.data());
  }
  state.counters["GFLOP/s"] =
      benchmark::Counter(2.0 * n * cin * cout * state.iterations() * 1e-9, benchmark::Counter::kIsRate);
  state.SetLabel(std::to_string(n) + " rows");
}
BENCHMARK(BM_DenseGemmRows)->Apply(DenseGemmArgs)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace flow4d::bench
