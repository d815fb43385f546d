// Sweep and trajectory files: each reader on files the test writes itself, by the project's writers and by
// hand (other field orders, types, elements), and every malformed file refused with a message.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <random>

#include "flow4d/error.h"
#include "formats/lzf.h"
#include "formats/point_cloud.h"
#include "formats/poses.h"
#include "tests/error_of.h"
#include "tests/scratch_dir.h"

namespace flow4d {
namespace {

using io::PointCloud;

PointCloud random_cloud(size_t n, bool ground, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-60.0f, 60.0f);
  PointCloud c;
  for (size_t i = 0; i < 3 * n; ++i) c.xyz.push_back(u(rng));
  if (ground)
    for (size_t i = 0; i < n; ++i) c.ground.push_back(uint8_t(rng() & 1));
  return c;
}

void write_text(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

using test::error_of;

TEST(LzfTest, RoundTripsAndRefusesCorruptStreams) {
  std::mt19937 rng(3);
  for (size_t n : {0, 1, 31, 32, 33, 1000, 70000}) {
    std::vector<uint8_t> data(n);
    for (size_t i = 0; i < n; ++i)
      data[i] = i < n / 2 || i < 100 ? uint8_t(rng()) : data[i - 100 + (i % 7 == 0)];  // random, then repeats
    const std::vector<uint8_t> packed = io::lzf_compress(data);
    EXPECT_EQ(io::lzf_decompress(packed, n), data) << n << " bytes";
    if (n == 70000) {
      EXPECT_LT(packed.size(), n) << "repetitive data should use back references";
    }
  }
  const std::vector<uint8_t> back_before_start = {0xe0 | 0x01, 0x00, 0x05};
  EXPECT_NE(error_of([&] { io::lzf_decompress(back_before_start, 10); }).find("before the start"), std::string::npos);
  const std::vector<uint8_t> short_literal = {5, 'a', 'b'};
  EXPECT_NE(error_of([&] { io::lzf_decompress(short_literal, 6); }).find("past the end"), std::string::npos);
  const std::vector<uint8_t> ok = {2, 'a', 'b', 'c'};
  EXPECT_NE(error_of([&] { io::lzf_decompress(ok, 4); }).find("declared"), std::string::npos);
  EXPECT_NE(error_of([&] { io::lzf_decompress(ok, 2); }).find("more data than declared"), std::string::npos);
}

TEST(PointCloudTest, WritersRoundTripBitwise) {
  test::ScratchDir dir("clouds");
  const PointCloud c = random_cloud(1234, true, 1), plain = random_cloud(777, false, 2);
  struct Case {
    std::string file;
    std::function<void(const std::string&, const PointCloud&)> write;
    bool keeps_ground;
  };
  const Case cases[] = {
      {"a.pcd", [](auto& p, auto& x) { io::write_pcd(p, x, io::PcdData::Ascii); }, true},
      {"b.pcd", [](auto& p, auto& x) { io::write_pcd(p, x, io::PcdData::Binary); }, true},
      {"c.pcd", [](auto& p, auto& x) { io::write_pcd(p, x, io::PcdData::BinaryCompressed); }, true},
      {"d.ply", [](auto& p, auto& x) { io::write_ply(p, x, false); }, true},
      {"e.ply", [](auto& p, auto& x) { io::write_ply(p, x, true); }, true},
      {"f.bin", [](auto& p, auto& x) { io::write_kitti_bin(p, x); }, false},
  };
  for (const auto& k : cases) {
    for (const PointCloud* src : {&c, &plain}) {
      const std::string path = dir / ((src == &c ? "g_" : "p_") + k.file);
      k.write(path, *src);
      const PointCloud back = io::read_point_cloud(path);
      EXPECT_EQ(back.xyz, src->xyz) << path;
      EXPECT_EQ(back.ground, k.keeps_ground ? src->ground : std::vector<uint8_t>{}) << path;
    }
  }
  EXPECT_THROW(io::write_pcd(dir / "g_a.pcd", c, io::PcdData::Ascii), Error);  // never replaces
  const PointCloud empty;
  io::write_pcd(dir / "empty.pcd", empty, io::PcdData::BinaryCompressed);
  EXPECT_EQ(io::read_pcd(dir / "empty.pcd").points(), 0u);
}

TEST(PointCloudTest, PcdFieldsInAnyOrderAndType) {
  test::ScratchDir dir("pcd");
  // z, an RGB-like U4, y as F8, a 3-count normal, x as F8, ground as U1: packed binary records.
  const std::string header =
      "# hand-made\nVERSION .7\nFIELDS z rgb y normal x ground\nSIZE 4 4 8 4 8 1\nTYPE F U F F F U\nCOUNT 1 1 1 3 1 1\n"
      "WIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA binary\n";
  std::string body;
  auto put = [&](auto v) { body.append(reinterpret_cast<const char*>(&v), sizeof v); };
  for (int i = 0; i < 2; ++i) {
    put(float(3.5f + i));
    put(uint32_t(0xffffff));
    put(double(-2.25 - i));
    for (int k = 0; k < 3; ++k) put(float(9));
    put(double(1.0 / 3.0 + i));
    put(uint8_t(i));
  }
  write_text(dir / "f.pcd", header + body);
  const PointCloud c = io::read_pcd(dir / "f.pcd");
  ASSERT_EQ(c.points(), 2u);
  EXPECT_EQ(c.xyz, (std::vector<float>{float(1.0 / 3.0), -2.25f, 3.5f, float(1.0 / 3.0 + 1), -3.25f, 4.5f}));
  EXPECT_EQ(c.ground, (std::vector<uint8_t>{0, 1}));
  write_text(dir / "a.pcd",
             "VERSION .7\nFIELDS y x z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\nDATA ascii\n1 2 3\n4 5 6\n");
  EXPECT_EQ(io::read_pcd(dir / "a.pcd").xyz, (std::vector<float>{2, 1, 3, 5, 4, 6}));
}

TEST(PointCloudTest, MalformedFilesAreRefusedWithAMessage) {
  test::ScratchDir dir("bad");
  const std::string ok_fields =
      "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\nPOINTS 3\n";
  const std::pair<std::string, std::string> cases[] = {
      {ok_fields, "no DATA line"},
      {"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F Q\nWIDTH 1\nDATA ascii\n1 2 3\n", "unsupported type"},
      {"VERSION .7\nFIELDS x y\nSIZE 4 4\nTYPE F F\nWIDTH 1\nDATA ascii\n1 2\n", "needs float fields x, y and z"},
      {"VERSION .7\nFIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 3\n", "different numbers of fields"},
      {ok_fields + "DATA binary\n" + std::string(20, '\0'), "truncated"},
      {ok_fields + "DATA ascii\n1 2 3\n4 5 6\n", "has 2 point lines, declares 3"},
      {ok_fields + "DATA ascii\n1 2 3\n4 5\n7 8 9\n", "fewer values"},
      {ok_fields + "DATA binary_compressed\n\x05", "truncated"},
      {ok_fields + "DATA lzma\n", "not ascii, binary or binary_compressed"},
      {"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 99999999999999999999\nDATA ascii\n", "is not a count"},
  };
  for (size_t i = 0; i < std::size(cases); ++i) {
    const std::string path = dir / ("bad" + std::to_string(i) + ".pcd");
    write_text(path, cases[i].first);
    const std::string e = error_of([&] { io::read_pcd(path); });
    EXPECT_NE(e.find(cases[i].second), std::string::npos) << "case " << i << ": " << e;
    EXPECT_NE(e.find(path), std::string::npos) << "the message names the file: " << e;
  }
  std::string compressed_wrong_size = ok_fields + "DATA binary_compressed\n";
  const uint32_t sizes[2] = {4, 35};  // 3 points x 12 bytes = 36
  compressed_wrong_size.append(reinterpret_cast<const char*>(sizes), 8)
      .append(
          "\x03"
          "abcd",
          5);
  write_text(dir / "cw.pcd", compressed_wrong_size);
  EXPECT_NE(error_of([&] { io::read_pcd(dir / "cw.pcd"); }).find("holds 35 bytes"), std::string::npos);

  write_text(dir / "odd.bin", std::string(20, '\0'));
  EXPECT_NE(error_of([&] { io::read_kitti_bin(dir / "odd.bin"); }).find("not a multiple of 16"), std::string::npos);
  write_text(dir / "be.ply", "ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty float x\nend_header\n");
  EXPECT_NE(error_of([&] { io::read_ply(dir / "be.ply"); }).find("big-endian"), std::string::npos);
  write_text(dir / "nox.ply",
             "ply\nformat ascii 1.0\nelement vertex 1\nproperty float y\nproperty float z\nend_header\n1 2\n");
  EXPECT_NE(error_of([&] { io::read_ply(dir / "nox.ply"); }).find("no x, y and z"), std::string::npos);
  write_text(dir / "short.ply",
             "ply\nformat binary_little_endian 1.0\nelement vertex 9\nproperty float x\nproperty float y\n"
             "property float z\nend_header\n" +
                 std::string(12, '\0'));
  EXPECT_NE(error_of([&] { io::read_ply(dir / "short.ply"); }).find("truncated"), std::string::npos);
  write_text(dir / "skip.ply",
             "ply\nformat binary_little_endian 1.0\nelement meta 999999999999\nproperty int a\nelement vertex 1\n"
             "property float x\nproperty float y\nproperty float z\nend_header\n" +
                 std::string(12, '\0'));
  EXPECT_NE(error_of([&] { io::read_ply(dir / "skip.ply"); }).find("declares more data than the file holds"),
            std::string::npos);
  write_text(
      dir / "wh.pcd",
      "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 999999999999\nHEIGHT 999999999999\nDATA binary\n");
  EXPECT_NE(error_of([&] { io::read_pcd(dir / "wh.pcd"); }).find("implausibly large"), std::string::npos);
  write_text(dir / "x.txt", "");
  EXPECT_NE(error_of([&] { io::read_point_cloud(dir / "x.txt"); }).find("unknown sweep format"), std::string::npos);
  EXPECT_NE(error_of([&] { io::read_point_cloud(dir / "missing.pcd"); }).find("cannot read"), std::string::npos);
}

TEST(PointCloudTest, PlyWithOtherElementsAndTypes) {
  test::ScratchDir dir("ply");
  write_text(dir / "a.ply",
             "ply\nformat ascii 1.0\ncomment x\nelement camera 1\nproperty float fov\nelement vertex 2\n"
             "property double x\nproperty double y\nproperty double z\nproperty uchar red\nelement face 1\n"
             "property list uchar int vertex_indices\nend_header\n60\n1.5 2.5 3.5 255\n-1 -2 -3 0\n3 0 1 0\n");
  EXPECT_EQ(io::read_ply(dir / "a.ply").xyz, (std::vector<float>{1.5f, 2.5f, 3.5f, -1, -2, -3}));
  std::string bin =
      "ply\nformat binary_little_endian 1.0\nelement meta 2\nproperty short a\nelement vertex 1\n"
      "property uchar ground\nproperty double z\nproperty float y\nproperty float x\nend_header\n";
  bin.append(4, '\x7f');  // two shorts of the element before the vertices
  const uint8_t g = 1;
  const double z = 0.125;
  const float y = -4, x = 8;
  bin.append(reinterpret_cast<const char*>(&g), 1).append(reinterpret_cast<const char*>(&z), 8);
  bin.append(reinterpret_cast<const char*>(&y), 4).append(reinterpret_cast<const char*>(&x), 4);
  write_text(dir / "b.ply", bin);
  const PointCloud b = io::read_ply(dir / "b.ply");
  EXPECT_EQ(b.xyz, (std::vector<float>{8, -4, 0.125f}));
  EXPECT_EQ(b.ground, (std::vector<uint8_t>{1}));
}

io::Pose rotation_z(double yaw, double tx, double ty, double tz) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {c, -s, 0, tx, s, c, 0, ty, 0, 0, 1, tz, 0, 0, 0, 1};
}

TEST(PosesTest, TumAndKittiTrajectories) {
  test::ScratchDir dir("poses");
  std::vector<io::TimedPose> truth;
  for (int i = 0; i < 5; ++i) truth.push_back({1.7e9 + 0.1 * i, rotation_z(0.3 * i - 0.5, 10.0 * i, -3.0, 1.5)});
  truth[4].pose = rotation_z(3.1, 1, 2, 3);  // near 180 degrees: the other quaternion branch
  io::write_tum_trajectory(dir / "t.txt", truth);
  const auto back = io::read_tum_trajectory(dir / "t.txt");
  ASSERT_EQ(back.size(), truth.size());
  for (size_t i = 0; i < truth.size(); ++i) {
    EXPECT_DOUBLE_EQ(back[i].time, truth[i].time);
    for (int k = 0; k < 16; ++k) EXPECT_NEAR(back[i].pose[k], truth[i].pose[k], 1e-12) << i << "," << k;
  }
  // KITTI: camera poses and Tr (LiDAR -> camera); the LiDAR's pose is Tr^-1 P Tr.
  const io::Pose tr = {0, -1, 0, 0.1, 0, 0, -1, -0.05, 1, 0, 0, -0.3, 0, 0, 0, 1};
  write_text(dir / "calib.txt", "P0: 1 0 0 0 0 1 0 0 0 0 1 0\nTr: 0 -1 0 0.1 0 0 -1 -0.05 1 0 0 -0.3\n");
  write_text(dir / "poses.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1 2\n");
  const auto k = io::read_kitti_poses(dir / "poses.txt", dir / "calib.txt");
  ASSERT_EQ(k.size(), 2u);
  const io::Pose want = io::multiply(io::rigid_inverse(tr), io::multiply(rotation_z(0, 0, 0, 2), tr));
  for (int i = 0; i < 16; ++i) EXPECT_NEAR(k[1].pose[i], want[i], 1e-12);
  EXPECT_NEAR(k[1].pose[3], 2.0, 1e-12) << "camera z forward is LiDAR x forward";
  EXPECT_EQ(io::read_kitti_poses(dir / "poses.txt", "").size(), 2u);

  const std::pair<std::string, std::string> bad[] = {
      {"2 0 0 0 0 1 0 0 0 0 1 0\n", "not rigid"},    {"1 0 0 0 0 1 0 0 0 0 1 nan\n", "not finite"},
      {"1 0 0 0 0 1 0 0 0 0 1\n", "has 11 numbers"}, {"1 0 0 0 0 1 0 0 0 0 1 zero\n", "is not a number"},
      {"-1 0 0 0 0 1 0 0 0 0 1 0\n", "not rigid"},  // a reflection
  };
  for (size_t i = 0; i < std::size(bad); ++i) {
    write_text(dir / "bad.txt", bad[i].first);
    const std::string e = error_of([&] { io::read_kitti_poses(dir / "bad.txt", ""); });
    EXPECT_NE(e.find(bad[i].second), std::string::npos) << i << ": " << e;
  }
  write_text(dir / "tq.txt", "1 0 0 0 0 0 0 2\n");
  EXPECT_NE(error_of([&] { io::read_tum_trajectory(dir / "tq.txt"); }).find("norm"), std::string::npos);
  write_text(dir / "tt.txt", "2 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n");
  EXPECT_NE(error_of([&] { io::read_tum_trajectory(dir / "tt.txt"); }).find("increase"), std::string::npos);
  write_text(dir / "nocal.txt", "P0: 1 0 0 0 0 1 0 0 0 0 1 0\n");
  EXPECT_NE(error_of([&] { io::read_kitti_calibration(dir / "nocal.txt"); }).find("no 'Tr:'"), std::string::npos);
}

}  // namespace
}  // namespace flow4d
