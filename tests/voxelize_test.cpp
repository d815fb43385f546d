// Warping and voxelization: the CPU reference against the definition (docs/model.md §1-2), and the GPU
// against the CPU bit for bit on every integer output and every warped point, with points aimed at voxel
// faces where float division on a GPU would otherwise put them in the neighbouring voxel.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <set>
#include <algorithm>
#include <limits>
#include <random>

#include "flow4d/error.h"
#include "host_ref/voxelize.h"
#include "cpu/voxelize.h"
#include "cpu/vfe.h"
#include "host_ref/point_features.h"
#include "ops/occupancy_bitmap.h"
#include "ops/voxelize.h"
#include "tests/bitwise.h"
#include "tests/gpu_test.h"
#include "tests/sparse_util.h"
#include "tests/thread_counts.h"

namespace flow4d {
namespace {

using core::FramePoints;
using core::Transform;
using core::VoxelSpec;

// A rotation about z by `yaw` and a translation, rounded to float32.
Transform yaw_transform(double yaw, float tx, float ty, float tz) {
  Transform T;
  const float c = float(std::cos(yaw)), s = float(std::sin(yaw));
  T.m = {{{c, -s, 0.001f, tx}, {s, c, -0.002f, ty}, {-0.001f, 0.002f, 1.0f, tz}}};
  return T;
}

std::vector<float> random_points(size_t n, uint32_t seed, float spread = 60.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> xy(-spread, spread), z(-4.0f, 4.0f);
  std::vector<float> p(3 * n);
  for (size_t i = 0; i < n; ++i) p[3 * i] = xy(rng), p[3 * i + 1] = xy(rng), p[3 * i + 2] = z(rng);
  return p;
}

// Floats in a monotonic integer order, to bisect between two floats.
int64_t ordered(float f) {
  int32_t i;
  std::memcpy(&i, &f, 4);
  return i >= 0 ? int64_t(i) : -int64_t(i & 0x7fffffff);
}
float from_ordered(int64_t o) {
  const int32_t i = o >= 0 ? int32_t(o) : int32_t(uint32_t(-o) | 0x80000000u);
  float f;
  std::memcpy(&f, &i, 4);
  return f;
}

// The smallest float p with voxel_cell(p) >= k: the face as float arithmetic sees it.
float first_in_cell(int64_t k, float min, float voxel) {
  const float guess = min + float(k) * voxel;
  int64_t lo = ordered(guess - 0.01f), hi = ordered(guess + 0.01f);
  while (lo < hi) {
    const int64_t mid = lo + (hi - lo) / 2;
    if (ref::voxel_cell(from_ordered(mid), min, voxel) >= k)
      hi = mid;
    else
      lo = mid + 1;
  }
  return from_ordered(lo);
}

// Points within a few ulps of every voxel face along each axis (and of the range ends).
std::vector<float> face_points(const VoxelSpec& spec, uint32_t seed) {
  const core::Grid g = spec.grid();
  const uint32_t dims[3] = {g.x, g.y, g.z};
  std::mt19937 rng(seed);
  std::vector<float> pts;
  for (int axis = 0; axis < 3; ++axis) {
    for (uint32_t k = 0; k <= dims[axis]; ++k) {
      float p = first_in_cell(k, spec.min[axis], spec.voxel);
      for (int i = 0; i < 3; ++i) p = std::nextafter(p, -INFINITY);
      for (int step = 0; step < 7; ++step, p = std::nextafter(p, INFINITY)) {
        float xyz[3] = {spec.min[0] + 1.0f + float(rng() % 500) * 0.2f, spec.min[1] + 0.3f, spec.min[2] + 0.1f};
        xyz[axis] = p;
        pts.insert(pts.end(), xyz, xyz + 3);
      }
    }
  }
  return pts;
}

// floor(RN32(d / v)) via float64: double rounding is exact for division (53 >= 2 * 24 + 2 bits).
int64_t cell_by_definition(float p, float min, float voxel) {
  const float d = p - min;
  const float q = float(double(d) / double(voxel));
  if (std::isnan(q) || q < 0) return -1;
  if (q >= 4294967296.0f) return INT64_MAX;
  return int64_t(std::floor(q));
}

TEST(VoxelRefTest, CellIsTheFloorOfTheCorrectlyRoundedQuotient) {
  const VoxelSpec spec;
  const auto pts = face_points(spec, 1);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-60, 60);
  size_t checked = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const int a = int(i % 3);
    ASSERT_EQ(ref::voxel_cell(pts[i], spec.min[a], spec.voxel), cell_by_definition(pts[i], spec.min[a], spec.voxel))
        << pts[i];
    ++checked;
  }
  for (int i = 0; i < 200000; ++i) {
    const float p = u(rng);
    ASSERT_EQ(ref::voxel_cell(p, -51.2f, 0.2f), cell_by_definition(p, -51.2f, 0.2f)) << p;
  }
  EXPECT_EQ(ref::voxel_cell(NAN, -51.2f, 0.2f), -1);
  EXPECT_EQ(ref::voxel_cell(-51.2f, -51.2f, 0.2f), 0);
  EXPECT_EQ(ref::voxel_cell(std::nextafter(-51.2f, -INFINITY), -51.2f, 0.2f), -1);
  EXPECT_GT(checked, 3000u);
}

TEST(VoxelRefTest, WarpIsTheFixedOrderOfRoundedOperations) {
  const Transform T = yaw_transform(0.3, 1.5f, -2.25f, 0.125f);
  const auto w = ref::warp_point(T, 10.1f, -3.7f, 1.3f);
  for (int r = 0; r < 3; ++r) {
    volatile float a = T.m[r][0] * 10.1f, b = T.m[r][1] * -3.7f, c = T.m[r][2] * 1.3f;
    volatile float s = a + b;
    volatile float s2 = s + c;
    volatile float expect = s2 + T.m[r][3];
    EXPECT_EQ(w[r], expect);
  }
}

TEST(VoxelRefTest, GridFromRangeAndBadSpecs) {
  VoxelSpec spec;
  spec.frames = 5;
  EXPECT_EQ(spec.grid(), (core::Grid{512, 512, 32, 5}));
  spec.min = {-51.2f, -51.2f, -2.2f};
  spec.max = {51.2f, 51.2f, 4.2f};
  EXPECT_EQ(spec.grid(), (core::Grid{512, 512, 32, 5}));
  spec.voxel = 0;
  EXPECT_THROW(spec.grid(), Error);
  spec.voxel = NAN;
  EXPECT_THROW(spec.grid(), Error);
  spec.voxel = 0.2f;
  spec.frames = 0;
  EXPECT_THROW(spec.grid(), Error);
  spec.frames = 2;
  spec.max[0] = spec.min[0];
  EXPECT_THROW(spec.grid(), Error);
}

// The CPU executor's bitmap voxelization gives the definition's result bit for bit, on one thread and on
// three (its points split into that many chunks, with sites whose points span chunks): empty, NaN and
// out-of-range points, points at voxel faces, several points a voxel, five warped frames, and a grid whose
// bitmap is too large beside the points (it takes the definition).
TEST(VoxelRefTest, FastVoxelizationEqualsTheDefinition) {
  auto expect_equal = [](std::span<const FramePoints> frames, const VoxelSpec& spec, const std::string& what) {
    const ref::Voxelization want = ref::voxelize(frames, spec);
    test::for_thread_counts({1, 3}, [&](int t) {
      const ref::Voxelization got = cpu::voxelize_fast(frames, spec);
      const std::string where = what + ", " + std::to_string(t) + " thread(s)";
      EXPECT_TRUE(test::bitwise_equal(got.warped, want.warped)) << where;
      EXPECT_EQ(got.sites.keys, want.sites.keys) << where;
      EXPECT_EQ(got.point_site, want.point_site) << where;
      EXPECT_EQ(got.order, want.order) << where;
      EXPECT_EQ(got.site_start, want.site_start) << where;
      EXPECT_TRUE(test::bitwise_equal(got.site_mean, want.site_mean)) << where;
    });
    return want.sites.size();
  };
  VoxelSpec spec;
  spec.frames = 2;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<float> none, odd = {nan, 0, 0, 100, 0, 0, 1.0f, 2.0f, 0.5f, 1.01f, 2.01f, 0.51f};
  for (const auto* pts : {&none, &odd}) {
    const FramePoints f[2] = {{*pts, Transform::identity(), 0}, {*pts, Transform::identity(), 1}};
    expect_equal(f, spec, std::to_string(pts->size() / 3) + " points");
  }
  const auto faces = face_points(spec, 3);
  const FramePoints at_faces{faces, Transform::identity(), 1};
  expect_equal({&at_faces, 1}, spec, "points at voxel faces");
  const auto dense = random_points(40000, 4, 1.5f);
  const FramePoints crowded{dense, yaw_transform(0.3, 0.5f, 0.2f, 0.0f), 0};
  EXPECT_LT(expect_equal({&crowded, 1}, spec, "several points a voxel"), 40000u / 3);
  spec.frames = 5;
  std::vector<std::vector<float>> pts;
  std::vector<FramePoints> frames;
  for (uint32_t t = 0; t < 5; ++t) pts.push_back(random_points(20000 + 1000 * t, 30 + t));
  for (uint32_t t = 0; t < 5; ++t) frames.push_back({pts[t], yaw_transform(0.02 * t, 0.5f * t, 0.1f * t, 0.02f), t});
  expect_equal(frames, spec, "five warped frames");
  spec.voxel = 0.05f;  // 2048 x 2048 x 128 cells: 8 M bitmap words beside 110 k points
  expect_equal(frames, spec, "a grid too large for the bitmap");
}

// The CPU executor's one-pass VFE against the definition (features -> Linear + ReLU -> mean): no points,
// dropped points, several points a voxel, five frames; and pc0's point features for the head.
TEST(VoxelRefTest, FastVfeMatchesTheDefinition) {
  const core::RowMatrix w = test::random_rows(9, 16, 21), b = test::random_rows(1, 16, 22);
  VoxelSpec spec;
  spec.frames = 3;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<std::vector<float>> cases = {{}, {nan, 0, 0, 100, 0, 0, 1.0f, 2.0f, 0.5f}, random_points(30000, 5, 1.5f)};
  for (size_t c = 0; c < cases.size(); ++c) {
    std::vector<FramePoints> frames;
    for (uint32_t t = 0; t < 3; ++t) frames.push_back({cases[c], yaw_transform(0.05 * t, 0.3f * t, 0, 0), t});
    const ref::Voxelization v = ref::voxelize(frames, spec);
    const core::RowMatrix points = ref::linear_rows(ref::vfe_features(v, spec), w, {b.data(), core::Activation::ReLU});
    const core::RowMatrix voxels = ref::segment_mean(points, v);
    SCOPED_TRACE("case " + std::to_string(c));
    EXPECT_LE(test::relative_error(cpu::voxel_features_fast(v, spec, w, b.data()), voxels), 1e-6);
    const size_t n = cases[c].size() / 3;  // frame 1's points
    EXPECT_LE(test::relative_error(cpu::point_features_fast(v, spec, w, b.data(), n, n), points.middleRows(n, n)),
              1e-6);
    if (c == 2) {
      EXPECT_LT(v.sites.size(), 3 * n / 3) << "the test wants several points a voxel";
    }
  }
  const VoxelSpec wide;
  const ref::Voxelization v = ref::voxelize({}, wide);
  EXPECT_THROW(cpu::point_features_fast(v, wide, w, b.data(), 0, 1), Error) << "points beyond the voxelization";
  EXPECT_THROW(cpu::voxel_features_fast(v, wide, test::random_rows(9, 8, 1), b.data()), Error) << "another layer shape";
}

class VoxelizeTest : public test::GpuTest {
 protected:
  // Every path (the sort, the bitmap, and the bitmap with its runs placed in reverse, so that each is
  // sorted), which must agree bit for bit; the sort path's result.
  ref::Voxelization run_gpu(std::span<const FramePoints> frames, const VoxelSpec& spec,
                            uint32_t quotient_error_ulps = 0) {
    ref::Voxelization sorted = run_path(frames, spec, quotient_error_ulps, ops::VoxelizePath::sort);
    for (auto path : {ops::VoxelizePath::bitmap, ops::VoxelizePath::bitmap_reversed})
      expect_identical(run_path(frames, spec, quotient_error_ulps, path), sorted);
    return sorted;
  }
  void expect_identical(const ref::Voxelization& bitmap, const ref::Voxelization& sorted) {
    EXPECT_TRUE(test::bitwise_equal(bitmap.warped, sorted.warped)) << "the paths warp differently";
    EXPECT_EQ(bitmap.sites.keys, sorted.sites.keys) << "the paths disagree";
    EXPECT_EQ(bitmap.point_site, sorted.point_site) << "the paths disagree";
    EXPECT_EQ(bitmap.site_start, sorted.site_start) << "the paths disagree";
    EXPECT_EQ(bitmap.order, sorted.order) << "the paths disagree";
    EXPECT_TRUE(test::bitwise_equal(bitmap.site_mean, sorted.site_mean)) << "the paths' means differ";
  }
  ref::Voxelization run_path(std::span<const FramePoints> frames, const VoxelSpec& spec, uint32_t quotient_error_ulps,
                             ops::VoxelizePath path) {
    vk::Sequence seq(ctx());
    const auto d = ops::voxelize(seq, frames, spec, quotient_error_ulps, path);
    auto h = ops::to_host(d);
    EXPECT_EQ(d.n_sites, h.sites.size());
    return h;
  }

  void expect_same(const ref::Voxelization& gpu, const ref::Voxelization& cpu) {
    ASSERT_EQ(gpu.warped.size(), cpu.warped.size());
    EXPECT_TRUE(test::bitwise_equal(gpu.warped, cpu.warped)) << "warped points differ";
    EXPECT_EQ(gpu.sites.keys, cpu.sites.keys);
    EXPECT_EQ(gpu.point_site, cpu.point_site);
    EXPECT_EQ(gpu.site_start, cpu.site_start);
    EXPECT_EQ(gpu.order, cpu.order);
    ASSERT_EQ(gpu.site_mean.size(), cpu.site_mean.size());
    double worst = 0;
    for (size_t i = 0; i < cpu.site_mean.size(); ++i)
      worst = std::max(
          worst, double(std::abs(gpu.site_mean[i] - cpu.site_mean[i])) / std::max(1.0f, std::abs(cpu.site_mean[i])));
    EXPECT_LE(worst, 1e-6) << "site means";  // GPU division is within 2.5 ulp
  }
};

TEST_F(VoxelizeTest, PointsAtVoxelFacesLandInTheSameVoxel) {
  VoxelSpec spec;
  const auto pts = face_points(spec, 7);
  const FramePoints frame{pts, Transform::identity(), 0};
  const auto cpu = ref::voxelize({&frame, 1}, spec);
  const auto gpu = run_gpu({&frame, 1}, spec);
  expect_same(gpu, cpu);
  size_t dropped = std::count(cpu.point_site.begin(), cpu.point_site.end(), -1);
  EXPECT_GT(dropped, 0u) << "points past both range ends must be dropped";
  EXPECT_LT(dropped, pts.size() / 3 / 4);
}

// The shader's cell (shaders/common/exact_cell.glsl: a float quotient corrected by exact integer
// comparisons) against the CPU's IEEE division at every voxel face, for voxel sizes whose quotients round
// differently (powers of two divide exactly, 1/3 and 0.15 never do), ranges that do not start at a
// multiple of the voxel, and the cells 2^k where the gap below the face halves. lavapipe divides exactly,
// so each range runs again with the quotient made 1, 2 and 3 ulps wrong (up and down), as other devices'
// division may be: the comparisons must still find the CPU's cell.
TEST_F(VoxelizeTest, FacesOfManyVoxelSizesLandInTheSameVoxel) {
  struct Range {
    float voxel, min, max;
  };
  for (const Range r : {Range{0.1f, -25.6f, 25.6f}, Range{0.15f, -30.0f, 30.0f}, Range{0.25f, -64.0f, 64.0f},
                        Range{1.0f / 3.0f, -40.0f, 40.0f}, Range{0.3f, -7.7f, 69.1f}, Range{0.05f, -3.3f, 3.1f},
                        Range{2.5f, -1000.0f, 1000.0f}}) {
    VoxelSpec spec;
    spec.voxel = r.voxel;
    spec.min = {r.min, r.min, -3.2f};
    spec.max = {r.max, r.max, 3.2f};
    const auto pts = face_points(spec, 11);
    const FramePoints frame{pts, Transform::identity(), 0};
    const auto cpu = ref::voxelize({&frame, 1}, spec);
    for (uint32_t ulps = 0; ulps <= 3; ++ulps) {
      SCOPED_TRACE("voxel " + std::to_string(r.voxel) + " from " + std::to_string(r.min) + ", quotient " +
                   std::to_string(ulps) + " ulp off");
      expect_same(run_gpu({&frame, 1}, spec, ulps), cpu);
    }
  }
  VoxelSpec spec;
  const FramePoints none{{}, Transform::identity(), 0};
  EXPECT_THROW(run_gpu({&none, 1}, spec, 4), Error) << "more than any device's division error";
}

// Offsets the shader settles before dividing, and quotients past 2^21 cells (beyond every grid).
TEST_F(VoxelizeTest, TinyAndHugeOffsets) {
  VoxelSpec spec;
  spec.min = {0.0f, 0.0f, 0.0f};
  spec.max = {51.2f, 51.2f, 6.4f};
  const float tiny = std::numeric_limits<float>::denorm_min(), sub = 1e-39f, big = 4.0e5f;
  const std::vector<float> pts = {
      tiny,
      sub,
      0.0f,
      -0.0f,
      -tiny,
      1.0f,
      1e-30f,
      0.1f,
      -0.0f,  // subnormal and zero offsets: cell 0; -tiny is out
      big,
      1.0f,
      1.0f,
      1.0f,
      1e30f,
      1.0f,
      1.0f,
      1.0f,
      INFINITY,  // far past the range
      std::nextafter(51.2f, 0.0f),
      51.2f * 0.999999f,
      std::nextafter(6.4f, 0.0f),  // the last cell
  };
  const FramePoints frame{pts, Transform::identity(), 0};
  const auto cpu = ref::voxelize({&frame, 1}, spec);
  expect_same(run_gpu({&frame, 1}, spec), cpu);
  EXPECT_EQ(cpu.point_site[0], 0) << "subnormal and zero offsets are in cell 0";
  EXPECT_EQ(cpu.point_site[1], -1) << "a negative subnormal is below the range";
  EXPECT_EQ(cpu.point_site[2], 0);
  EXPECT_EQ(std::count(cpu.point_site.begin() + 3, cpu.point_site.begin() + 6, -1), 3);
  EXPECT_GE(cpu.point_site[6], 0);
}

TEST_F(VoxelizeTest, FiveWarpedFramesMatchTheReference) {
  VoxelSpec spec;
  spec.frames = 5;
  std::vector<std::vector<float>> pts;
  std::vector<FramePoints> frames;
  for (uint32_t t = 0; t < 5; ++t) pts.push_back(random_points(3000 + 500 * t, 10 + t));
  for (uint32_t t = 0; t < 5; ++t) frames.push_back({pts[t], yaw_transform(0.01 * t, 0.7f * t, -0.1f * t, 0.01f), t});
  const auto cpu = ref::voxelize(frames, spec);
  expect_same(run_gpu(frames, spec), cpu);
  // Sites of every frame are present, interleaved in key order (t fastest).
  std::set<int> ts;
  for (uint32_t k : cpu.sites.keys) ts.insert(core::coord_of(k, cpu.sites.grid).t);
  EXPECT_EQ(ts.size(), 5u);
}

TEST_F(VoxelizeTest, EdgeCases) {
  VoxelSpec spec;
  spec.frames = 2;
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = INFINITY;
  const std::vector<std::vector<float>> cases = {
      {},                                                                                  // empty
      {1.0f, 2.0f, 0.5f},                                                                  // one point
      {1.01f, 1.01f, 0.01f, 1.02f, 1.03f, 0.02f, 1.05f, 1.1f, 0.1f, 1.01f, 1.01f, 0.01f},  // one voxel, a duplicate
      {nan, 0, 0, 0, nan, 0, 0, 0, nan, 1, 1, 1},               // NaN in each coordinate, then a good point
      {100, 0, 0, 0, -100, 0, 0, 0, 9, inf, 0, 0, -inf, 0, 0},  // all out of range
      {-51.2f, -51.2f, -3.2f, 51.2f, 0, 0, std::nextafter(51.2f, 0.0f), std::nextafter(51.2f, 0.0f),
       std::nextafter(3.2f, 0.0f)},  // the grid's borders
  };
  for (size_t c = 0; c < cases.size(); ++c) {
    const FramePoints f[2] = {{cases[c], Transform::identity(), 0}, {cases[c], Transform::identity(), 1}};
    const auto cpu = ref::voxelize(f, spec);
    SCOPED_TRACE("case " + std::to_string(c));
    expect_same(run_gpu(f, spec), cpu);
  }
  // Expectations that pin the reference itself.
  const FramePoints one{cases[2], Transform::identity(), 0};
  const auto v = ref::voxelize({&one, 1}, spec);
  ASSERT_EQ(v.sites.size(), 1u);
  EXPECT_EQ(v.site_points(0), 4u);
  const FramePoints border{cases[5], Transform::identity(), 0};
  const auto b = ref::voxelize({&border, 1}, spec);
  EXPECT_EQ(b.point_site[0], 0) << "the range minimum is inside";
  EXPECT_EQ(b.point_site[1], -1) << "x = max is outside (cell 512)";
  EXPECT_EQ(b.sites.coord(1), (core::Coord{511, 511, 31, 0})) << "just below max is the last cell";
}

TEST_F(VoxelizeTest, SegmentMeanOfPointFeatures) {
  VoxelSpec spec;
  auto pts = random_points(20000, 5, 1.0f);  // dense: several points per voxel
  const FramePoints frame{pts, Transform::identity(), 0};
  const auto cpu = ref::voxelize({&frame, 1}, spec);
  const core::RowMatrix feats = test::random_rows(20000, 16, 9);
  const core::RowMatrix expect = ref::segment_mean(feats, cpu);

  vk::Sequence seq(ctx());
  const auto d = ops::voxelize(seq, {&frame, 1}, spec);
  auto fbuf = test::upload_rows(ctx(), feats);
  vk::Buffer means(ctx(), uint64_t(d.n_sites) * 16 * 4);
  ops::segment_mean(seq, d, *fbuf, 16, means);
  seq.run();
  const auto got = test::download_rows(means, d.n_sites, 16);
  EXPECT_LE(test::relative_error(got, expect), 1e-6);
  EXPECT_LT(cpu.sites.size(), 20000u / 2) << "the test wants several points per voxel";
}

TEST_F(VoxelizeTest, DeterministicRunToRun) {
  VoxelSpec spec;
  spec.frames = 2;
  auto a = random_points(30000, 21), b = random_points(30000, 22);
  const FramePoints f[2] = {{a, yaw_transform(0.2, 1, 2, 0), 0}, {b, Transform::identity(), 1}};
  const auto first = run_gpu(f, spec), second = run_gpu(f, spec);
  EXPECT_EQ(first.sites.keys, second.sites.keys);
  EXPECT_EQ(first.point_site, second.point_site);
  EXPECT_TRUE(test::bitwise_equal(first.site_mean, second.site_mean));
  const auto c1 = ref::voxelize(f, spec), c2 = ref::voxelize(f, spec);
  EXPECT_TRUE(test::bitwise_equal(c1.site_mean, c2.site_mean));
}

// Voxels holding from one point to thousands, in a scrambled point order: the bitmap path places each
// site's points by counting in whatever order the device runs them and then sorts each run that is out of
// order (insertion sort up to 32 points, heapsort past them; bitmap_reversed makes every run need it), so
// its order must still be the reference's.
TEST_F(VoxelizeTest, CrowdedVoxelsKeepPointOrder) {
  VoxelSpec spec;
  spec.frames = 2;
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> jitter(0.01f, 0.19f);
  std::vector<float> pts;
  for (int crowd : {1, 2, 31, 32, 33, 100, 4000}) {  // one voxel per crowd size, its points spread over the frame
    const float x = 1.0f + 0.4f * float(crowd % 97), y = -2.0f - 0.2f * float(crowd % 13);
    for (int i = 0; i < crowd; ++i) pts.insert(pts.end(), {x + jitter(rng), y + jitter(rng), 0.2f + jitter(rng)});
  }
  std::vector<size_t> order(pts.size() / 3);
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), rng);
  std::vector<float> scrambled;
  for (size_t i : order) scrambled.insert(scrambled.end(), pts.begin() + 3 * i, pts.begin() + 3 * i + 3);
  const auto background = random_points(5000, 8);
  const FramePoints f[2] = {{scrambled, Transform::identity(), 0}, {background, yaw_transform(0.1, 1, 0, 0), 1}};
  const auto cpu = ref::voxelize(f, spec);
  expect_same(run_gpu(f, spec), cpu);
  uint32_t largest = 0;
  for (size_t s = 0; s < cpu.sites.size(); ++s) largest = std::max(largest, cpu.site_points(s));
  EXPECT_EQ(largest, 4000u) << "the test wants a voxel past the insertion sort's runs";
}

// The automatic choice: the bitmap for a dense window of the default grid, the sort where the grid's
// bitmap would be many times the points, and a refusal where a forced bitmap cannot be bound.
TEST_F(VoxelizeTest, PathChoice) {
  VoxelSpec spec;
  spec.frames = 5;
  EXPECT_TRUE(ops::voxelize_takes_bitmap(ctx(), 500000, spec.grid()));
  EXPECT_FALSE(ops::voxelize_takes_bitmap(ctx(), 1000, spec.grid()));
  VoxelSpec huge = spec;  // 4000 x 4000 x 32 x 5 cells: a 320 MB bitmap
  huge.min = {-400.0f, -400.0f, -3.2f};
  huge.max = {400.0f, 400.0f, 3.2f};
  const bool fits = ops::bitmap_words(huge.grid()) * 4 <= ctx().limits().max_storage_buffer_range;
  EXPECT_EQ(ops::voxelize_takes_bitmap(ctx(), 1u << 30, huge.grid()), fits) << "a bitmap past the binding limit";
  const std::vector<float> one = {1, 2, 0.5f};
  const FramePoints f{one, Transform::identity(), 0};
  vk::Sequence seq(ctx());
  if (!fits) {
    EXPECT_THROW(ops::voxelize(seq, {&f, 1}, huge, 0, ops::VoxelizePath::bitmap), Error);
  }
  EXPECT_EQ(ops::voxelize(seq, {&f, 1}, huge, 0, ops::VoxelizePath::automatic).n_sites, 1u);
}

TEST_F(VoxelizeTest, BadInputIsRefused) {
  VoxelSpec spec;
  std::vector<float> bad = {1, 2};  // not a multiple of 3
  const FramePoints f{bad, Transform::identity(), 0};
  vk::Sequence seq(ctx());
  EXPECT_THROW(ops::voxelize(seq, {&f, 1}, spec), Error);
  EXPECT_THROW(ref::voxelize({&f, 1}, spec), Error);
  std::vector<float> ok = {1, 2, 3};
  const FramePoints late{ok, Transform::identity(), 3};  // t beyond the grid's single frame
  EXPECT_THROW(ops::voxelize(seq, {&late, 1}, spec), Error);
}

}  // namespace
}  // namespace flow4d
