#pragma once
// LiDAR sweeps as files: KITTI .bin (float32 x, y, z, intensity), PCD (PCL's format: ascii, binary and
// binary_compressed; fields in any order; x/y/z as F4 or F8) and PLY (ascii and binary little-endian,
// vertex x/y/z). A field or vertex property named `ground` (integer, non-zero = ground) is read as the
// sweep's ground mask. Every size is checked against the file before anything is allocated. A PCD row
// (ascii or binary) whose x, y and z are all NaN, PCL's invalid point in a non-dense cloud, is no point: it
// is dropped with its other fields; a row with only some coordinates NaN, or an infinite one, is refused.
#include <cstdint>
#include <string>
#include <vector>

namespace flow4d::io {

struct PointCloud {
  std::vector<float> xyz;       // 3 per point
  std::vector<uint8_t> ground;  // 1 per point where the file has a `ground` field, else empty
  size_t points() const { return xyz.size() / 3; }
};

// By extension: .bin, .pcd, .ply (case-insensitive). Throws flow4d::Error naming the file and the problem.
PointCloud read_point_cloud(const std::string& path);
bool is_point_cloud_file(const std::string& path);

PointCloud read_kitti_bin(const std::string& path);
PointCloud read_pcd(const std::string& path);
PointCloud read_ply(const std::string& path);

// Writers, for tests and conversion. Never replace an existing file.
enum class PcdData { Ascii, Binary, BinaryCompressed };
void write_kitti_bin(const std::string& path, const PointCloud& cloud);
void write_pcd(const std::string& path, const PointCloud& cloud, PcdData data);
void write_ply(const std::string& path, const PointCloud& cloud, bool binary);

// The whole file (refusing more than `limit` bytes), and the output helper the writers share.
std::string read_file(const std::string& path, uint64_t limit = uint64_t(1) << 32);
void write_new_file(const std::string& path, const std::string& bytes);

}  // namespace flow4d::io
