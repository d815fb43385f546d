// Inputs that were refused, or refused with a misleading message (issue-driven): PCL's invalid points in a
// PCD, a NaN first TUM timestamp, LZF-compressed (and otherwise compressed) .h5 logs, and HDF5's own error
// dump on stderr.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <thread>

#include "formats/h5log.h"
#include "formats/lzf.h"
#include "formats/point_cloud.h"
#include "formats/poses.h"
#include "tests/error_of.h"
#include "tests/scratch_dir.h"

namespace flow4d {
namespace {

using test::error_of;
constexpr float kNan = std::numeric_limits<float>::quiet_NaN();

void write_text(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

bool has(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// Rows 1 and 3 are PCL's invalid points: every writer's format must drop them and keep the ground flags
// of the others in step.
TEST(InputChecksTest, PcdRowsOfNanAreDroppedWithTheirOtherFields) {
  test::ScratchDir dir("pcd_nan");
  io::PointCloud c;
  c.xyz = {1, 2, 3, kNan, kNan, kNan, 4, 5, 6, kNan, kNan, kNan, 7, 8, 9};
  c.ground = {1, 1, 0, 0, 1};
  const std::vector<float> kept = {1, 2, 3, 4, 5, 6, 7, 8, 9};
  const std::vector<uint8_t> kept_ground = {1, 0, 1};
  const std::pair<const char*, io::PcdData> formats[] = {
      {"a.pcd", io::PcdData::Ascii}, {"b.pcd", io::PcdData::Binary}, {"c.pcd", io::PcdData::BinaryCompressed}};
  for (const auto& [name, data] : formats) {
    io::write_pcd(dir / name, c, data);
    const io::PointCloud r = io::read_pcd(dir / name);
    EXPECT_EQ(r.xyz, kept) << name;
    EXPECT_EQ(r.ground, kept_ground) << name;
  }
  // As PCL itself writes a non-dense cloud: lower-case nan, an rgb field, the invalid row first.
  write_text(dir / "pcl.pcd",
             "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\n"
             "COUNT 1 1 1 1\nWIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n"
             "nan nan nan 0\n1.5 -2 3e1 255\n-nan -nan -nan 7\n");
  EXPECT_EQ(io::read_pcd(dir / "pcl.pcd").xyz, (std::vector<float>{1.5f, -2, 30}));
}

TEST(InputChecksTest, PcdRowsPartlyNanOrInfiniteAreRefusedByRow) {
  test::ScratchDir dir("pcd_partial");
  const std::string header = "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nHEIGHT 1\nDATA ascii\n";
  const std::string rows[] = {"1 nan 3", "inf 2 3", "1 2 -inf"};
  for (size_t i = 0; i < std::size(rows); ++i) {
    const std::string path = dir / ("p" + std::to_string(i) + ".pcd");
    write_text(path, header + "0 0 0\n" + rows[i] + "\n0 0 0\n");
    const std::string e = error_of([&] { io::read_pcd(path); });
    EXPECT_TRUE(has(e, "point 1 (line 9)")) << "names the row and its line: " << e;
    EXPECT_TRUE(has(e, "non-finite coordinate")) << e;
    EXPECT_TRUE(has(e, path)) << e;
  }
  io::PointCloud c;
  c.xyz = {0, 0, 0, 1, kNan, 3};
  io::write_pcd(dir / "b.pcd", c, io::PcdData::Binary);
  const std::string e = error_of([&] { io::read_pcd(dir / "b.pcd"); });
  EXPECT_TRUE(has(e, "point 1 has a non-finite coordinate")) << e;
  write_text(dir / "word.pcd", header + "0 0 0\n1 two 3\n0 0 0\n");
  EXPECT_TRUE(has(error_of([&] { io::read_pcd(dir / "word.pcd"); }), "'two' is not a number"));
}

TEST(InputChecksTest, TumNanTimestampIsBlamedOnItsOwnLine) {
  test::ScratchDir dir("tum_nan");
  write_text(dir / "first.txt", "# timestamp tx ty tz qx qy qz qw\nnan 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n");
  const std::string e = error_of([&] { io::read_tum_trajectory(dir / "first.txt"); });
  EXPECT_TRUE(has(e, "line 2 (pose 0)")) << e;
  EXPECT_TRUE(has(e, "timestamp is NaN or infinite")) << e;
  EXPECT_FALSE(has(e, "pose 1")) << e;
  write_text(dir / "later.txt", "0 0 0 0 0 0 0 1\n\n2 0 0 0 0 0 0 1\ninf 0 0 0 0 0 0 1\n");
  EXPECT_TRUE(has(error_of([&] { io::read_tum_trajectory(dir / "later.txt"); }), "line 4 (pose 2): the timestamp"));
  write_text(dir / "back.txt", "5 0 0 0 0 0 0 1\n4 0 0 0 0 0 0 1\n");
  EXPECT_TRUE(has(error_of([&] { io::read_tum_trajectory(dir / "back.txt"); }), "line 2 (pose 1): timestamps must"));
}

// A one-frame log as h5py writes one with create_dataset(..., compression=<filter>, chunks=(4, 3)): `lidar`
// chunked through HDF5 filter `filter` (optional, as h5py sets LZF), each chunk's stored bytes made by
// `encode` and written as they are, so no filter need be registered to write it; `pose` plain.
using Encode = std::function<std::vector<uint8_t>(const std::vector<uint8_t>& chunk)>;
void write_filtered_log(const std::string& path, const std::vector<float>& lidar, H5Z_filter_t filter,
                        const Encode& encode) {
  const hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  const hid_t group = H5Gcreate2(file, "100", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  const hsize_t rows = lidar.size() / 3, dims[2] = {rows, 3}, chunk[2] = {4, 3};
  const unsigned values[3] = {4, 261, 4 * 3 * sizeof(float)};  // h5py's: filter version, h5py's, chunk bytes
  const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
  H5Pset_chunk(dcpl, 2, chunk);
  H5Pset_filter(dcpl, filter, H5Z_FLAG_OPTIONAL, 3, values);
  const hid_t space = H5Screate_simple(2, dims, nullptr);
  const hid_t ds = H5Dcreate2(group, "lidar", H5T_IEEE_F32LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
  ASSERT_GE(ds, 0);
  for (hsize_t r = 0; r < rows; r += 4) {
    std::vector<uint8_t> raw(values[2], 0);  // an edge chunk is stored whole, padded
    std::memcpy(raw.data(), &lidar[3 * r], std::min<hsize_t>(4, rows - r) * 3 * sizeof(float));
    const std::vector<uint8_t> stored = encode(raw);
    const hsize_t offset[2] = {r, 0};
    ASSERT_GE(H5Dwrite_chunk(ds, H5P_DEFAULT, 0, offset, stored.size(), stored.data()), 0);
  }
  const float pose[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  const hsize_t pose_dims[2] = {4, 4};
  const hid_t pose_space = H5Screate_simple(2, pose_dims, nullptr);
  const hid_t pose_ds = H5Dcreate2(group, "pose", H5T_IEEE_F32LE, pose_space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  H5Dwrite(pose_ds, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, pose);
  for (hid_t d : {ds, pose_ds}) H5Dclose(d);
  for (hid_t s : {space, pose_space}) H5Sclose(s);
  H5Pclose(dcpl);
  H5Gclose(group);
  H5Fclose(file);
}

std::vector<float> ramp(size_t rows) {
  std::vector<float> v(3 * rows);
  for (size_t i = 0; i < v.size(); ++i) v[i] = float(i % 7) * 0.5f - float(i / 7);
  return v;
}

TEST(InputChecksTest, LzfCompressedLogIsRead) {
  test::ScratchDir dir("h5_lzf");
  const std::vector<float> lidar = ramp(10);  // three chunks, the last one partly filled
  write_filtered_log(dir / "lzf.h5", lidar, io::kLzfHdf5Filter, [](const std::vector<uint8_t>& raw) {
    return io::lzf_compress({raw.data(), raw.size()});
  });
  const io::LogReader log(dir / "lzf.h5");
  EXPECT_EQ(log.read(0).lidar, lidar);
}

TEST(InputChecksTest, UnreadableCompressionIsNamedWithTheWayOut) {
  test::ScratchDir dir("h5_filters");
  const std::vector<float> lidar = ramp(6);
  write_filtered_log(dir / "blosc.h5", lidar, 32001, [](const std::vector<uint8_t>& raw) { return raw; });
  std::string e = error_of([&] { io::LogReader(dir / "blosc.h5").read(0); });
  EXPECT_TRUE(has(e, "dataset 'lidar'")) << e;
  EXPECT_TRUE(has(e, "HDF5 filter 32001")) << e;
  EXPECT_TRUE(has(e, "h5repack -f NONE")) << e;
  EXPECT_FALSE(has(e, "expected type")) << e;
  // LZF this reader has, on data that is not LZF: the data is blamed, not the type.
  write_filtered_log(dir / "bad_lzf.h5", lidar, io::kLzfHdf5Filter, [](const std::vector<uint8_t>&) {
    return std::vector<uint8_t>{0xff, 0xff, 0xff};
  });
  e = error_of([&] { io::LogReader(dir / "bad_lzf.h5").read(0); });
  EXPECT_TRUE(has(e, "HDF5 filter 32000")) << e;
  EXPECT_TRUE(has(e, "does not decompress")) << e;
}

// A file HDF5 recognises (its superblock is there) but cannot open: the tail of it is gone.
std::string truncated_h5(const test::ScratchDir& dir) {
  const std::string path = dir / "truncated.h5";
  const hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  const hsize_t dims[1] = {4096};
  const hid_t space = H5Screate_simple(1, dims, nullptr);
  const hid_t ds = H5Dcreate2(file, "x", H5T_IEEE_F32LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  const std::vector<float> zeros(4096, 0.0f);
  H5Dwrite(ds, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, zeros.data());
  H5Dclose(ds);
  H5Sclose(space);
  H5Fclose(file);
  std::filesystem::resize_file(path, std::filesystem::file_size(path) / 2);
  return path;
}

// HDF5 keeps its automatic error printing per thread: a reader on a thread of its own must be as quiet as
// one on the main thread.
TEST(InputChecksTest, Hdf5PrintsNoErrorStackOnAnyThread) {
  test::ScratchDir dir("h5_quiet");
  const std::string path = truncated_h5(dir);
  std::string e;
  testing::internal::CaptureStderr();
  std::thread([&] { e = error_of([&] { io::LogReader log(path); }); }).join();
  const std::string printed = testing::internal::GetCapturedStderr();
  EXPECT_TRUE(has(e, "cannot open")) << e;
  EXPECT_FALSE(has(printed, "HDF5-DIAG")) << printed;
}

TEST(InputChecksTest, CliReadingACorruptLogPrintsNoHdf5ErrorStack) {
  test::ScratchDir dir("h5_quiet_cli");
  const std::string path = truncated_h5(dir);
  const std::string cmd = std::string(FLOW4D_CLI_PATH) + " infer --baseline pose --input " + path + " --output " +
                          (dir / "out.h5") + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[4096];
  for (size_t n; (n = fread(buf, 1, sizeof buf, p)) > 0;) out.append(buf, n);
  EXPECT_NE(pclose(p), 0) << out;
  EXPECT_TRUE(has(out, "error")) << out;
  EXPECT_FALSE(has(out, "HDF5-DIAG")) << out;
}

}  // namespace
}  // namespace flow4d
