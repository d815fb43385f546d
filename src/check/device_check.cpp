#include "check/device_check.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <set>

#include "cpu/network.h"
#include "host_ref/kernel_map.h"
#include "host_ref/point_features.h"
#include "host_ref/conv_tiles.h"
#include "host_ref/sparse_conv.h"
#include "model/layer_check.h"
#include "model/vulkan_network.h"
#include "model/weights.h"
#include "ops/ground_segmentation.h"
#include "ops/hash_table.h"
#include "ops/point_head.h"
#include "ops/rows.h"
#include "ops/conv_order.h"
#include "ops/sparse_conv.h"
#include "ops/voxelize.h"
#include "sparse/site_set.h"
#include "synth/lidar_scene.h"
#include "vk/buffer.h"
#include "vk/sequence.h"

namespace flow4d::check {

namespace {

constexpr double kFloatTolerance = 1e-5;     // max |gpu - cpu| / max(1, max |cpu|)
constexpr double kFlowTolerance = 1e-4;      // metres
constexpr double kHalfFlowTolerance = 1e-3;  // metres, float16 storage (docs/api.md, Precision)

double gpu_ms(const vk::Sequence& seq) {
  uint64_t ns = 0;
  for (const auto& t : seq.timings()) ns += t.ns();
  return ns * 1e-6;
}

std::string count(size_t n, const char* what) {
  std::string digits = std::to_string(n), out;
  for (size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) out += ',';
    out += digits[i];
  }
  return out + " " + what;
}

std::string sci(const char* label, double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%s %.2g", label, v);
  return b;
}

template <class T>
bool bitwise(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

// Integer results: identical, or the first index where they differ.
template <class T>
std::string compare_ints(const std::vector<T>& gpu, const std::vector<T>& cpu, bool& pass) {
  pass = gpu == cpu;
  if (pass) return "identical";
  if (gpu.size() != cpu.size()) return "size " + std::to_string(gpu.size()) + " vs " + std::to_string(cpu.size());
  const size_t i = size_t(std::mismatch(gpu.begin(), gpu.end(), cpu.begin()).first - gpu.begin());
  return "first difference at " + std::to_string(i) + ": " + std::to_string(gpu[i]) + " vs " + std::to_string(cpu[i]);
}

core::RowMatrix random_rows(uint32_t rows, uint32_t cols, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  core::RowMatrix m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = u(rng);
  return m;
}

CheckResult float_result(std::string op, std::string size, double err, double ms) {
  return {std::move(op), std::move(size), sci("max rel", err), err <= kFloatTolerance, ms};
}

// The order a conv walks a map's rows in (ops/conv_order.h), per offset group, against its definition.
CheckResult check_row_orders(const std::string& op, const ops::DeviceKernelMap& gpu, const core::KernelMap& cpu) {
  std::vector<uint32_t> got, want;
  for (const ops::RowOrder& order : gpu.orders) {
    const std::vector<uint32_t> pairs = order.pairs->download_as<uint32_t>(size_t(cpu.n_out) * 2);
    got.insert(got.end(), pairs.begin(), pairs.end());
    for (uint32_t o : ref::conv_row_order(cpu, order.group))
      want.insert(want.end(), {ref::offset_mask(cpu, o, order.group), o});
  }
  bool pass = false;
  const std::string measure = gpu.orders.empty() ? "natural order (no orders built)" : compare_ints(got, want, pass);
  return {op, count(cpu.n_out, "rows") + ", " + std::to_string(gpu.orders.size()) + " offset group(s)", measure,
          pass || (gpu.orders.empty() && !ref::walks_in_mask_order(cpu.K)), 0};
}

// One conv through a map (nullptr: identity) on the device and on the CPU, with bias and LeakyReLU.
CheckResult check_conv(vk::Context& ctx, const std::string& op, const core::KernelMap* cpu_map,
                       const ops::DeviceKernelMap* gpu_map, uint32_t n_in, uint32_t n_out, uint32_t cin, uint32_t cout,
                       std::mt19937& rng) {
  const uint32_t K = cpu_map ? cpu_map->K : 1;
  const core::RowMatrix x = random_rows(n_in, cin, rng);
  core::ConvWeights w(K, cin, cout);
  w.w = random_rows(K * cin, cout, rng) * (1.0f / std::sqrt(float(K * cin)));
  std::vector<float> bias(cout);
  for (auto& b : bias) b = std::uniform_real_distribution<float>(-0.5f, 0.5f)(rng);
  const ref::ConvTerm cpu_term{&x, cpu_map, &w};
  const core::RowMatrix want = ref::sparse_conv({&cpu_term, 1}, {bias.data(), core::Activation::LeakyReLU, 0.01f});

  auto xb = ops::upload_rows(ctx, x), wb = ops::upload_rows(ctx, w.w);
  vk::Buffer bb(ctx, cout * 4ull), y(ctx, uint64_t(n_out) * cout * 4);
  bb.upload(bias);
  vk::Sequence seq(ctx);
  const ops::ConvTerm term{xb.get(), cin, gpu_map, wb.get()};
  // Twice: the second run is timed (the first may include pipeline compilation) and must repeat the
  // first bit for bit (docs/principles.md principle 2).
  core::RowMatrix got[2];
  for (core::RowMatrix& g : got) {
    seq.clear_timings();
    ops::sparse_conv(seq, {&term, 1}, n_out, cout, {&bb, core::Activation::LeakyReLU, 0.01f}, y);
    seq.run();
    g = ops::download_rows(y, n_out, cout);
  }
  const std::string size = count(n_out, "sites") + ", " + std::to_string(cin) + " -> " + std::to_string(cout);
  if (got[0].size() > 0 && std::memcmp(got[0].data(), got[1].data(), size_t(got[0].size()) * 4) != 0)
    return {op, size, "two runs differ (not deterministic)", false, gpu_ms(seq)};
  return float_result(op, size, ref::relative_error(got[1], want), gpu_ms(seq));
}

// A whole network on the device (in the given tuning's variants) against the CPU executor, by final flow.
CheckResult check_network(vk::Context& ctx, const model::ModelGraph& g, const model::ModelInput& in,
                          const std::vector<float>& pc0, const model::ConvTuning& tuning, const std::string& name,
                          bool half = false) {
  model::VulkanNetwork gpu(ctx, g, half);
  model::Profile profile;
  gpu.set_profile(&profile);
  gpu.set_tuning(&tuning);
  const model::ModelOutput a = model::run_network(g, in, gpu), b = cpu::run_flow4d_cpu(g, in);
  const double diff = model::max_abs_diff(model::compose_flow(pc0, in, a).flow, model::compose_flow(pc0, in, b).flow);
  double ms = 0;
  for (const auto& d : profile.dispatches) ms += d.ns() * 1e-6;
  return {name, count(a.sites, "sites"), sci("max |flow diff| m", diff),
          diff <= (half ? kHalfFlowTolerance : kFlowTolerance), ms};
}

// A kept command buffer run again on the next window (one point fewer per frame, the ego 0.1 m on)
// against that window recorded afresh by an executor that never reuses: a replay must give its bits.
CheckResult check_replay(vk::Context& ctx, const model::ModelGraph& g, const model::ModelInput& in) {
  const std::string name = "Flow4D, 5 frames, replayed";
  model::ModelInput next = in;
  for (auto& frame : next.points) frame.resize(frame.size() >= 3 ? frame.size() - 3 : 0);
  for (auto& T : next.to_reference) T.m[0][3] += 0.1f;
  next.pc0_kept.resize(next.pc0_model_points());
  model::VulkanNetwork reusing(ctx, g), recording(ctx, g);
  recording.set_reuse_commands(false);
  model::run_network(g, in, reusing);  // learns the sizes
  model::run_network(g, in, reusing);  // recorded at them, kept
  model::Profile profile;
  reusing.set_profile(&profile);
  const model::ModelOutput a = model::run_network(g, next, reusing), b = model::run_network(g, next, recording);
  double ms = 0;
  for (const auto& d : profile.dispatches) ms += d.ns() * 1e-6;
  if (reusing.replays() != 1) return {name, count(a.sites, "sites"), "recorded, not replayed", false, ms};
  const bool same = a.pc0_site == b.pc0_site && a.residual.size() == b.residual.size() &&
                    std::memcmp(a.residual.data(), b.residual.data(), a.residual.size() * 4) == 0;
  return {name, count(a.sites, "sites"), same ? "identical to a fresh recording" : "differs from a fresh recording",
          same, ms};
}

// The fused point head on pc0 (frame F - 2) of the window, with random weights and voxel features.
CheckResult check_point_head(vk::Context& ctx, std::span<const core::FramePoints> points, const core::VoxelSpec& spec,
                             const ref::Voxelization& cv, std::mt19937& rng) {
  const size_t pc0 = points.size() - 2;
  uint32_t first = 0;
  for (size_t t = 0; t < pc0; ++t) first += uint32_t(points[t].xyz.size() / 3);
  const uint32_t n = uint32_t(points[pc0].xyz.size() / 3);
  const core::RowMatrix vfe_w = random_rows(9, 16, rng), w1 = random_rows(32, 32, rng), w2 = random_rows(32, 3, rng);
  const std::vector<float> vfe_b(16, 0.1f), b1(32, 0.1f), b2(3, 0.0f);
  const core::RowMatrix voxel_features = random_rows(uint32_t(cv.sites.size()), 16, rng);
  const core::RowMatrix point_features =
      ref::linear_rows(ref::vfe_features(cv, spec), vfe_w, {vfe_b.data(), core::Activation::ReLU}).middleRows(first, n);
  const std::span<const int32_t> site(cv.point_site.data() + first, n);
  const ref::HeadOutput want = ref::point_head(point_features, site, voxel_features, {w1, b1, w2, b2});

  vk::Sequence seq(ctx);
  const ops::DeviceVoxelization dv = ops::voxelize(seq, points, spec);
  if (!ops::fused_head_fits(ctx, dv.n_sites))
    return {"point head (fused)", "", "not run: the sites exceed one binding", true, 0};
  auto packed = ops::pack_head_weights(ctx, vfe_w, vfe_b, {w1, b1, w2, b2});
  auto vf = ops::upload_rows(ctx, voxel_features);
  vk::Buffer residual(ctx, std::max(n, 1u) * 12ull), sites(ctx, std::max(n, 1u) * 4ull);
  seq.clear_timings();
  ops::point_head(seq, dv, spec, *packed, *vf, first, n, {residual, sites});
  seq.run();
  bool pass = false;
  std::string measure =
      "sites: " + compare_ints(sites.download_as<int32_t>(n), std::vector<int32_t>(site.begin(), site.end()), pass);
  const double err = ref::relative_error(ops::download_rows(residual, n, 3), want.residual);
  if (pass) {
    pass = err <= kFloatTolerance;
    measure = sci("residual max rel", err);
  }
  return {"point head (fused)", count(n, "pc0 points"), measure, pass, gpu_ms(seq)};
}

}  // namespace

std::vector<CheckResult> run_device_checks(vk::Context& ctx, const CheckOptions& o) {
  std::vector<CheckResult> results;
  synth::SceneOptions so = o.av2_scale ? synth::SceneOptions::av2() : synth::SceneOptions::tiny();
  so.frames = 5;
  so.seed = o.seed;
  const std::vector<io::FrameData> frames = synth::make_scene(so);
  model::ModelConfig cfg;  // the released model: 5 frames, OpenSceneFlow's range
  const std::vector<model::LogFrame> window = io::model_frames(frames);
  const model::ModelInput in = model::prepare_input(window, cfg);
  std::vector<core::FramePoints> points;
  size_t n_points = 0;
  for (uint32_t t = 0; t < cfg.num_frames(); ++t) {
    points.push_back({in.points[t], in.to_reference[t], t});
    n_points += in.points[t].size() / 3;
  }

  // Warp and voxelize: every integer identical, the warped points and the voxel means bitwise.
  const ref::Voxelization cv = ref::voxelize(points, cfg.voxels);
  {
    vk::Sequence seq(ctx);
    const ops::DeviceVoxelization dv = ops::voxelize(seq, points, cfg.voxels);
    const ref::Voxelization gv = ops::to_host(dv);
    bool pass = false;
    std::string measure = "site keys: " + compare_ints(gv.sites.keys, cv.sites.keys, pass);
    if (pass) measure = "point sites: " + compare_ints(gv.point_site, cv.point_site, pass);
    if (pass) {
      pass = bitwise(gv.warped, cv.warped) && bitwise(gv.site_mean, cv.site_mean);
      measure = pass ? "identical (warp and means bitwise)" : "warped points or voxel means differ in some bit";
    }
    results.push_back({"warp + voxelize", count(n_points, "points") + " -> " + count(cv.sites.size(), "sites"), measure,
                       pass, gpu_ms(seq)});
  }

  {  // Ground segmentation of pc0 (generated logs are in the ego frame: the ground is z = 0).
    ref::GroundParams gp;
    gp.ground_z = 0;
    const auto& pc0 = frames[frames.size() - 2].lidar;
    ops::GroundTimes t;
    const std::vector<uint8_t> gpu = ops::segment_ground(ctx, pc0, gp, &t), cpu = ref::segment_ground(pc0, gp);
    const bool pass = gpu == cpu;
    results.push_back({"ground segmentation", count(pc0.size() / 3, "points"),
                       pass ? "identical labels" : "labels differ", pass, t.gpu_ms});
  }

  // The site set on the device, from the CPU's keys, so each later check depends on its op alone.
  const core::SiteSet& sites = cv.sites;
  const uint32_t n = uint32_t(sites.size());
  auto keys = std::make_shared<vk::Buffer>(ctx, uint64_t(n) * 4);
  keys->upload(sites.keys);
  sparse::SiteSet level0(sites.grid, n, keys);

  {  // Hash table: every key finds its row; keys that are absent find -1.
    vk::Sequence seq(ctx);
    const ops::HashTable& h = level0.hash(seq);
    std::vector<uint32_t> queries = sites.keys;
    const std::set<uint32_t> present(sites.keys.begin(), sites.keys.end());
    for (uint32_t k : sites.keys)
      if (k + 1 < sites.grid.volume() && !present.count(k + 1)) queries.push_back(k + 1);
    std::vector<int32_t> want(queries.size(), -1);
    for (uint32_t i = 0; i < n; ++i) want[i] = int32_t(i);
    vk::Buffer qb(ctx, queries.size() * 4), rows(ctx, queries.size() * 4);
    qb.upload(queries);
    ops::query_hash(seq, h, qb, uint32_t(queries.size()), rows);
    seq.run();
    bool pass = false;
    const std::string measure = compare_ints(rows.download_as<int32_t>(queries.size()), want, pass);
    results.push_back({"hash build + query", count(n, "keys") + ", " + count(queries.size() - n, "absent"), measure,
                       pass, gpu_ms(seq)});
  }

  // Kernel maps: identical tables.
  const core::KernelShape pool{{2, 2, 2, 1}};
  for (const core::KernelShape k :
       {core::KernelShape{{3, 3, 3, 1}}, core::KernelShape{{1, 1, 1, 3}}, core::KernelShape{{3, 3, 3, 3}}}) {
    vk::Sequence seq(ctx);
    const ops::DeviceKernelMap& m = level0.submanifold(seq, k);
    seq.run();
    bool pass = false;
    const std::string measure =
        compare_ints(m.table->download_as<int32_t>(size_t(m.n_out) * m.K), ref::submanifold_map(sites, k).table, pass);
    results.push_back({"kernel map " + k.str(), count(n, "sites"), measure, pass, gpu_ms(seq)});
  }
  const ref::Downsample cd = ref::downsample(sites, pool);
  {
    vk::Sequence seq(ctx);
    const ops::DeviceDownsample& d = level0.downsample(seq, pool);
    seq.run();
    bool pass = false;
    std::string measure = compare_ints(d.out_keys->download_as<uint32_t>(d.n_out), cd.out.keys, pass);
    if (pass)
      measure = compare_ints(d.map.table->download_as<int32_t>(size_t(d.map.n_out) * d.map.K), cd.map.table, pass);
    results.push_back({"pooling map " + pool.str(), count(n, "sites") + " -> " + count(cd.out.size(), "sites"), measure,
                       pass, gpu_ms(seq)});
  }
  const core::KernelMap c_inverse = ref::inverse_map(cd);
  {
    vk::Sequence seq(ctx);
    const ops::DeviceKernelMap& m = level0.inverse(seq, pool);
    seq.run();
    bool pass = false;
    const std::string measure =
        compare_ints(m.table->download_as<int32_t>(size_t(m.n_out) * m.K), c_inverse.table, pass);
    results.push_back({"inverse map " + pool.str(), count(cd.out.size(), "sites") + " -> " + count(n, "sites"), measure,
                       pass, gpu_ms(seq)});
  }

  // Convolutions through those maps (the device's own maps, checked identical above).
  std::mt19937 rng(o.seed);
  {
    vk::Sequence seq(ctx);
    const ops::DeviceKernelMap& m = level0.submanifold(seq, {{3, 3, 3, 1}});
    const ops::DeviceDownsample& d = level0.downsample(seq, pool);
    const ops::DeviceKernelMap& inv = level0.inverse(seq, pool);
    seq.run();
    const core::KernelMap cm = ref::submanifold_map(sites, {{3, 3, 3, 1}});
    results.push_back(check_row_orders("conv row order (3,3,3,1)", m, cm));
    results.push_back(check_row_orders("conv row order inverse " + pool.str(), inv, c_inverse));
    results.push_back(check_conv(ctx, "sparse conv (3,3,3,1)", &cm, &m, n, n, 16, 16, rng));
    results.push_back(check_conv(ctx, "sparse conv (3,3,3,1)", &cm, &m, n, n, 32, 64, rng));
    results.push_back(
        check_conv(ctx, "pooling conv " + pool.str(), &cd.map, &d.map, n, uint32_t(cd.out.size()), 16, 32, rng));
    results.push_back(
        check_conv(ctx, "inverse conv " + pool.str(), &c_inverse, &inv, uint32_t(cd.out.size()), n, 32, 16, rng));
    results.push_back(check_conv(ctx, "conv 1x1x1x1", nullptr, nullptr, n, n, 48, 16, rng));
  }

  {  // Row op of the VFE and the head: Linear + bias + ReLU on every point.
    const core::RowMatrix x = random_rows(uint32_t(n_points), 9, rng), w = random_rows(9, 16, rng);
    std::vector<float> bias(16, 0.1f);
    const core::RowMatrix want = ref::linear_rows(x, w, {bias.data(), core::Activation::ReLU});
    auto xb = ops::upload_rows(ctx, x), wb = ops::upload_rows(ctx, w);
    vk::Buffer bb(ctx, 64), y(ctx, n_points * 64);
    bb.upload(bias);
    vk::Sequence seq(ctx);
    ops::linear_rows(seq, *xb, uint32_t(n_points), 9, *wb, 16, {&bb, core::Activation::ReLU}, y);
    seq.run();
    results.push_back(float_result("linear rows + ReLU", count(n_points, "rows") + ", 9 -> 16",
                                   ref::relative_error(ops::download_rows(y, uint32_t(n_points), 16), want),
                                   gpu_ms(seq)));
  }

  results.push_back(check_point_head(ctx, points, cfg.voxels, cv, rng));

  // The whole network with deterministic pseudo-random weights of the official shapes, in the conv variants
  // this device was tuned for (`flow4d tune`), if it was; and the residual block type on a 2-frame window.
  const model::ConvTuning tuning = model::load_default_tuning(ctx);
  const std::string variants =
      tuning.size() ? "tuned (" + std::to_string(tuning.size()) + " shapes)" : "default variants";
  const auto& pc0 = frames[frames.size() - 2].lidar;
  results.push_back(
      check_network(ctx, model::untrained_graph(cfg, o.seed), in, pc0, tuning, "Flow4D, 5 frames, " + variants));
  results.push_back(check_replay(ctx, model::untrained_graph(cfg, o.seed), in));
  model::ModelConfig conv4d;
  conv4d.block = "Conv4D";
  conv4d.voxels.frames = 2;
  const model::ModelInput in2 = model::prepare_input(std::span(window).last(2), conv4d);
  results.push_back(
      check_network(ctx, model::untrained_graph(conv4d, o.seed), in2, pc0, tuning, "Flow4D, Conv4D blocks, 2 frames"));
  // DeltaFlow (OpenSceneFlow's default configuration) on the same 5-frame window: its delta, 3D MinkUNet
  // and Flow4D's head through the same walk.
  model::ModelConfig deltaflow = cfg;
  deltaflow.model = model::kDeltaFlow;
  results.push_back(check_network(ctx, model::untrained_graph(deltaflow, o.seed), in, pc0, tuning,
                                  "DeltaFlow, 5 frames, " + variants));
  if (ctx.info().storage_buffer_16bit)
    results.push_back(check_network(ctx, model::untrained_graph(cfg, o.seed), in, pc0, tuning,
                                    "Flow4D, 5 frames, float16 storage", true));
  else
    results.push_back({"Flow4D, 5 frames, float16 storage", "", "not run: the device has no 16-bit storage", true, 0});
  return results;
}

}  // namespace flow4d::check
