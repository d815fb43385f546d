#include "formats/point_cloud.h"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "flow4d/error.h"
#include "io/output_path.h"

namespace flow4d::io {

namespace {

std::string lower_extension(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return e;
}

}  // namespace

std::string read_file(const std::string& path, uint64_t limit) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) throw Error("cannot read '" + path + "': " + ec.message());
  if (size > limit)
    throw Error("'" + path + "' is " + std::to_string(size) + " bytes, more than the " + std::to_string(limit) +
                " this reader accepts");
  std::ifstream in(path, std::ios::binary);
  std::string bytes(size, '\0');
  if (!in.read(bytes.data(), std::streamsize(size))) throw Error("cannot read '" + path + "'");
  return bytes;
}

void write_new_file(const std::string& path, const std::string& bytes) {
  check_output_path(path, false);
  write_file_atomically(path, bytes, Existing::refuse);
}

bool is_point_cloud_file(const std::string& path) {
  const std::string e = lower_extension(path);
  return e == ".bin" || e == ".pcd" || e == ".ply";
}

PointCloud read_point_cloud(const std::string& path) {
  const std::string e = lower_extension(path);
  if (e == ".bin") return read_kitti_bin(path);
  if (e == ".pcd") return read_pcd(path);
  if (e == ".ply") return read_ply(path);
  throw Error("'" + path + "': unknown sweep format (.bin, .pcd or .ply)");
}

PointCloud read_kitti_bin(const std::string& path) {
  const std::string bytes = read_file(path);
  if (bytes.size() % 16)
    throw Error("'" + path + "' is " + std::to_string(bytes.size()) +
                " bytes, not a multiple of 16 (float32 x, y, z, intensity per point)");
  PointCloud c;
  const size_t n = bytes.size() / 16;
  c.xyz.resize(3 * n);
  for (size_t i = 0; i < n; ++i) std::memcpy(&c.xyz[3 * i], bytes.data() + 16 * i, 12);
  return c;
}

void write_kitti_bin(const std::string& path, const PointCloud& c) {
  std::string bytes(16 * c.points(), '\0');
  for (size_t i = 0; i < c.points(); ++i) std::memcpy(bytes.data() + 16 * i, &c.xyz[3 * i], 12);  // intensity 0
  write_new_file(path, bytes);
}

}  // namespace flow4d::io
