// The point head on the device, fused (shaders/point_head.comp) and as separate row ops, against its CPU
// definition (ref::point_head after the VFE's per-point features), from no points to 60 k, with dropped
// points (out of range, NaN) and pc0 anywhere in the window; and under binding limits that send the fused
// head's outputs through ranges and its input to the row ops' windows.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "flow4d/error.h"
#include "host_ref/point_features.h"
#include "host_ref/point_head.h"
#include "cpu/point_head.h"
#include "ops/point_head.h"
#include "ops/voxelize.h"
#include "tests/gpu_test.h"
#include "tests/sparse_util.h"

namespace flow4d {
namespace {

using core::RowMatrix;

constexpr double kTolerance = 1e-5;  // relative to max(1, max |cpu|), as the other row ops

struct Weights {
  RowMatrix vfe_w = test::random_rows(9, 16, 1), w1 = test::random_rows(32, 32, 2, 0.3f),
            w2 = test::random_rows(32, 3, 3, 0.3f);
  std::vector<float> vfe_b = row(test::random_rows(1, 16, 4)), b1 = row(test::random_rows(1, 32, 5)),
                     b2 = row(test::random_rows(1, 3, 6));
  static std::vector<float> row(const RowMatrix& m) { return {m.data(), m.data() + m.size()}; }
  ref::HeadWeights head() const { return {w1, b1, w2, b2}; }
};

// Frames of points spread over the range, a few per voxel, with some outside it and some NaN.
std::vector<std::vector<float>> frames_of(size_t points, uint32_t frames, uint32_t seed, float half_xy = 12.0f,
                                          float half_z = 2.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> xy(-half_xy, half_xy), z(-half_z, half_z);
  std::vector<std::vector<float>> out(frames);
  for (auto& f : out)
    for (size_t i = 0; i < points; ++i) {
      if (i % 97 == 5)
        f.insert(f.end(), {80.0f, 0.0f, 0.0f});  // past the range
      else if (i % 211 == 7)
        f.insert(f.end(), {std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f});
      else
        f.insert(f.end(), {xy(rng), xy(rng), z(rng)});
    }
  return out;
}

struct HeadRun {
  std::vector<int32_t> site;
  RowMatrix residual, point_features, hidden;
};

enum class Path { fused, rows };

// The head for frame `pc0` of `frames` on `ctx`, with `keep` also reading back its intermediate rows.
// The window of `frames` (identity poses) and where frame `pc0`'s points sit in it.
struct Window {
  core::VoxelSpec spec;
  std::vector<core::FramePoints> frames;
  uint32_t first = 0, n = 0;
};
Window window_of(const std::vector<std::vector<float>>& frames, uint32_t pc0) {
  Window win;
  win.spec.frames = uint32_t(frames.size());
  for (uint32_t t = 0; t < frames.size(); ++t) {
    win.frames.push_back({frames[t], core::Transform::identity(), t});
    if (t < pc0) win.first += uint32_t(frames[t].size() / 3);
  }
  win.n = uint32_t(frames[pc0].size() / 3);
  return win;
}

HeadRun run_head(vk::Context& ctx, const std::vector<std::vector<float>>& frames, uint32_t pc0,
                 const RowMatrix& voxel_features, const Weights& w, Path path, bool keep) {
  const Window win = window_of(frames, pc0);
  const core::VoxelSpec& spec = win.spec;
  const uint32_t first = win.first, n = win.n;
  vk::Sequence seq(ctx);
  const ops::DeviceVoxelization v = ops::voxelize(seq, win.frames, spec);
  auto vf = test::upload_rows(ctx, voxel_features);
  auto packed = ops::pack_head_weights(ctx, w.vfe_w, w.vfe_b, w.head());
  auto vfe_w = test::upload_rows(ctx, w.vfe_w), w1 = test::upload_rows(ctx, w.w1), w2 = test::upload_rows(ctx, w.w2);
  auto vfe_b = test::upload_vector(ctx, w.vfe_b), b1 = test::upload_vector(ctx, w.b1),
       b2 = test::upload_vector(ctx, w.b2);
  const uint64_t rows = std::max(n, 1u);
  vk::Buffer residual(ctx, rows * 12), site(ctx, rows * 4), features(ctx, rows * 64), hidden(ctx, rows * 128);
  const ops::HeadOutputs out{residual, site, keep ? &features : nullptr, keep ? &hidden : nullptr};
  if (path == Path::fused)
    ops::point_head(seq, v, spec, *packed, *vf, first, n, out);
  else
    ops::point_head_rows(seq, v, spec, {*vfe_w, *vfe_b, *w1, *b1, *w2, *b2}, *vf, first, n, out);
  seq.run();
  HeadRun r{site.download_as<int32_t>(n), test::download_rows(residual, n, 3), {}, {}};
  if (keep) {
    r.point_features = test::download_rows(features, n, 16);
    r.hidden = test::download_rows(hidden, n, 32);
  }
  return r;
}

struct Reference {
  std::vector<int32_t> site;
  RowMatrix point_features;
  ref::HeadOutput head;
};

Reference cpu_head(const std::vector<std::vector<float>>& frames, uint32_t pc0, const RowMatrix& voxel_features,
                   const Weights& w) {
  const Window win = window_of(frames, pc0);
  const core::VoxelSpec& spec = win.spec;
  const uint32_t first = win.first, n = win.n;
  const ref::Voxelization v = ref::voxelize(win.frames, spec);
  Reference r;
  r.site.assign(v.point_site.begin() + first, v.point_site.begin() + first + n);
  r.point_features = ref::linear_rows(ref::vfe_features(v, spec), w.vfe_w, {w.vfe_b.data(), core::Activation::ReLU})
                         .middleRows(first, n);
  r.head = ref::point_head(r.point_features, r.site, voxel_features, w.head());
  return r;
}

size_t site_count(const std::vector<std::vector<float>>& frames) {
  const Window win = window_of(frames, 0);
  return ref::voxelize(win.frames, win.spec).sites.size();
}

void expect_matches(const HeadRun& gpu, const Reference& cpu, bool keep, const std::string& what) {
  EXPECT_EQ(gpu.site, cpu.site) << what;
  EXPECT_LE(test::relative_error(gpu.residual, cpu.head.residual), kTolerance) << what;
  if (!keep) return;
  EXPECT_LE(test::relative_error(gpu.point_features, cpu.point_features), kTolerance) << what;
  EXPECT_LE(test::relative_error(gpu.hidden, cpu.head.hidden), kTolerance) << what;
}

class PointHeadTest : public test::GpuTest {};

// The CPU executor's head (a two-term conv, AVX2 where the processor has it) against the definition, from
// no points to 20 k, with dropped points; and the same refusals.
TEST(PointHeadRefTest, TheExecutorsHeadIsTheDefinitionWithinRounding) {
  const Weights w;
  std::mt19937 rng(12);
  for (size_t n : {size_t(0), size_t(1), size_t(777), size_t(20000)}) {
    const uint32_t sites = 300;
    std::vector<int32_t> site(n);
    for (size_t i = 0; i < n; ++i) site[i] = i % 13 == 3 ? -1 : int32_t(rng() % sites);
    const RowMatrix points = test::random_rows(n, 16, 21), voxels = test::random_rows(sites, 16, 22);
    const ref::HeadOutput want = ref::point_head(points, site, voxels, w.head());
    for (cpu::CpuKernels kernels : test::cpu_kernels_here()) {
      const ref::HeadOutput got = cpu::point_head_fast(points, site, voxels, w.head(), kernels);
      EXPECT_LE(test::relative_error(got.hidden, want.hidden), kTolerance)
          << n << " points, " << cpu::cpu_kernels_name(kernels);
      EXPECT_LE(test::relative_error(got.residual, want.residual), kTolerance)
          << n << " points, " << cpu::cpu_kernels_name(kernels);
    }
  }
  const RowMatrix points = test::random_rows(4, 16, 1), voxels = test::random_rows(3, 16, 2);
  const std::vector<int32_t> past = {0, 1, 2, 3}, short_list = {0, 1};
  EXPECT_THROW(ref::point_head(points, past, voxels, w.head()), Error) << "a site past the voxel features";
  EXPECT_THROW(ref::point_head(points, short_list, voxels, w.head()), Error) << "fewer sites than points";
  for (cpu::CpuKernels kernels : test::cpu_kernels_here()) {
    EXPECT_THROW(cpu::point_head_fast(points, past, voxels, w.head(), kernels), Error)
        << "a site past the voxel features";
    EXPECT_THROW(cpu::point_head_fast(points, short_list, voxels, w.head(), kernels), Error)
        << "fewer sites than points";
  }
}

TEST_F(PointHeadTest, FusedAndRowOpHeadsMatchTheReference) {
  const Weights w;
  for (size_t points : {0, 1, 2000, 60000}) {
    const auto frames = frames_of(points, 3, uint32_t(points) + 1);
    const RowMatrix voxel_features = test::random_rows(site_count(frames), 16, 7);
    for (uint32_t pc0 : {0u, 1u}) {
      const Reference cpu = cpu_head(frames, pc0, voxel_features, w);
      if (points >= 2000) {
        ASSERT_GT(std::count(cpu.site.begin(), cpu.site.end(), -1), 0) << "the test wants dropped points";
        ASSERT_GT(cpu.head.residual.cwiseAbs().maxCoeff(), 0.1f) << "the test wants a residual that is not ~0";
      }
      for (Path path : {Path::fused, Path::rows})
        for (bool keep : {false, true}) {
          const std::string what = std::to_string(points) + " points, pc0 = frame " + std::to_string(pc0) +
                                   (path == Path::fused ? ", fused" : ", row ops") + (keep ? ", kept rows" : "");
          expect_matches(run_head(ctx(), frames, pc0, voxel_features, w, path, keep), cpu, keep, what);
        }
    }
  }
}

// 1 MiB per binding: the voxel features fit one binding but 20 k points' hidden rows (2.5 MiB) do not, so
// the fused head binds its outputs in ranges; 512 KiB: the voxel features do not fit either, so the
// network's head takes the row ops, which read them in windows. (Points packed into a 4 x 4 x 2.8 m box
// keep the sites between the two limits.)
TEST_F(PointHeadTest, UnderBindingLimitsBothHeadsMatchTheReference) {
  const Weights w;
  const auto frames = frames_of(20000, 2, 9, 2.0f, 1.4f);
  const size_t sites = site_count(frames);
  const RowMatrix voxel_features = test::random_rows(sites, 16, 8);
  const Reference cpu = cpu_head(frames, 0, voxel_features, w);
  vk::Context mib({.validation = true, .max_storage_buffer_range = 1 << 20});
  ASSERT_TRUE(ops::fused_head_fits(mib, uint32_t(sites))) << sites << " sites";
  ASSERT_GT(20000u * 128u, 1u << 20) << "the test no longer needs output ranges";
  expect_matches(run_head(mib, frames, 0, voxel_features, w, Path::fused, true), cpu, true, "1 MiB, fused");
  vk::Context small({.validation = true, .max_storage_buffer_range = 512 << 10});
  EXPECT_FALSE(ops::fused_head_fits(small, uint32_t(sites))) << sites << " sites";
  expect_matches(run_head(small, frames, 0, voxel_features, w, Path::rows, true), cpu, true, "512 KiB, row ops");
  EXPECT_THROW(run_head(small, frames, 0, voxel_features, w, Path::fused, false), Error);
  EXPECT_EQ(
      mib.validation_errors() + mib.validation_warnings() + small.validation_errors() + small.validation_warnings(),
      0u);
}

TEST_F(PointHeadTest, BadShapesAreRefused) {
  const Weights w;
  const RowMatrix wrong = test::random_rows(9, 8, 1);
  EXPECT_THROW(ops::pack_head_weights(ctx(), wrong, w.vfe_b, w.head()), Error);
  const RowMatrix pf = test::random_rows(4, 16, 2), vf = test::random_rows(3, 16, 3);
  const std::vector<int32_t> sites = {0, 1, -1};  // one short of the 4 points
  EXPECT_THROW(ref::point_head(pf, sites, vf, w.head()), Error);
  const auto frames = frames_of(100, 2, 4);
  const RowMatrix voxel_features = test::random_rows(site_count(frames), 16, 5);
  const Window win = window_of(frames, 0);
  const core::VoxelSpec& spec = win.spec;
  vk::Sequence seq(ctx());
  const ops::DeviceVoxelization v = ops::voxelize(seq, win.frames, spec);
  auto vfb = test::upload_rows(ctx(), voxel_features);
  auto packed = ops::pack_head_weights(ctx(), w.vfe_w, w.vfe_b, w.head());
  vk::Buffer residual(ctx(), 1200), site(ctx(), 400);
  EXPECT_THROW(ops::point_head(seq, v, spec, *packed, *vfb, 150, 100, {residual, site}), Error)
      << "points past the window";
  auto vfe_w = test::upload_rows(ctx(), w.vfe_w), w1 = test::upload_rows(ctx(), w.w1),
       w2 = test::upload_rows(ctx(), w.w2);
  auto vfe_b = test::upload_vector(ctx(), w.vfe_b), b1 = test::upload_vector(ctx(), w.b1),
       b2 = test::upload_vector(ctx(), w.b2);
  EXPECT_THROW(
      ops::point_head_rows(seq, v, spec, {*vfe_w, *vfe_b, *w1, *b1, *w2, *b2}, *vfb, 150, 100, {residual, site}), Error)
      << "row ops: points past the window";
  vk::Buffer tiny(ctx(), 12);
  EXPECT_THROW(ops::point_head(seq, v, spec, *packed, *vfb, 0, 100, {tiny, site}), Error) << "residual too small";
}

}  // namespace
}  // namespace flow4d
