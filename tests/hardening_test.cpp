// Hostile and broken inputs, each with a clear message (issue-driven: every case here once gave silent
// garbage, a crash or an out-of-memory): weights with impossible values or loose metadata, safetensors with
// malformed offsets, logs whose frame names or declared sizes are wrong.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <cmath>

#include "flow4d/model.h"
#include "formats/h5log.h"
#include "io/output_path.h"
#include "io/safetensors.h"
#include "model/weights.h"
#include "tests/error_of.h"
#include "tests/scratch_dir.h"

namespace flow4d {
namespace {

using test::error_of;

std::string weights_with(const test::ScratchDir& dir, const std::string& name,
                         const std::function<void(core::TensorMap&)>& edit,
                         const std::function<void(std::map<std::string, std::string>&)>& meta = {}) {
  core::TensorMap w = model::random_flow4d_weights(1);
  edit(w);
  model::ModelConfig cfg;
  auto m = model::metadata_for(cfg, "test");
  if (meta) meta(m);
  const std::string path = dir / name;
  io::write_safetensors(path, w, m, true);
  return path;
}

TEST(HardeningTest, ImpossibleWeightValuesAreRefused) {
  test::ScratchDir dir("weights_values");
  const std::pair<std::function<void(core::TensorMap&)>, std::string> cases[] = {
      {[](auto& w) { w["embedder_4D.feature_net.pfn_layers.0.0.weight"].data[3] = NAN; }, "is not finite"},
      {[](auto& w) { w["embedder_4D.feature_net.pfn_layers.0.0.weight"].data[0] = INFINITY; }, "is not finite"},
      {[](auto& w) { w.begin()->second.data[0] = 3e38f; }, "implausibly large"},
  };
  for (size_t i = 0; i < std::size(cases); ++i) {
    const std::string path = weights_with(dir, "w" + std::to_string(i) + ".safetensors", cases[i].first);
    const std::string e = error_of([&] { Model::load(path); });
    EXPECT_NE(e.find(cases[i].second), std::string::npos) << i << ": " << e;
    EXPECT_NE(e.find("tensor '"), std::string::npos) << "names the tensor: " << e;
  }
  const std::string var = weights_with(dir, "var.safetensors", [](auto& w) {
    for (auto& [k, t] : w)
      if (k.find("running_var") != std::string::npos) {
        t.data[0] = -1;
        break;
      }
  });
  EXPECT_NE(error_of([&] { Model::load(var); }).find("negative variance"), std::string::npos);
}

TEST(HardeningTest, WeightsMetadataIsParsedStrictly) {
  test::ScratchDir dir("weights_meta");
  const std::pair<std::pair<std::string, std::string>, std::string> cases[] = {
      {{"num_frames", "4294967301"}, "num_frames"},
      {{"num_frames", "5abc"}, "num_frames"},
      {{"num_frames", "2.5"}, "num_frames"},
      {{"num_frames", "1"}, "num_frames"},
      {{"voxel_size", "true"}, "voxel_size"},
      {{"voxel_size", "[0.2, \"a\", 0.2]"}, "voxel_size"},
      {{"voxel_size", "-0.2"}, "voxel_size"},
      {{"point_cloud_range", "[0, 0, 0, 1, 1, null]"}, "point_cloud_range"},
  };
  for (size_t i = 0; i < std::size(cases); ++i) {
    const auto& kv = cases[i].first;
    const std::string& want = cases[i].second;
    const std::string path = weights_with(
        dir, "m" + std::to_string(i) + ".safetensors", [](auto&) {}, [&](auto& m) { m[kv.first] = kv.second; });
    const std::string e = error_of([&] { Model::load(path); });
    EXPECT_NE(e.find(want), std::string::npos) << kv.first << "=" << kv.second << ": " << e;
    EXPECT_NE(e.find(path), std::string::npos) << e;
  }
}

TEST(HardeningTest, MalformedDataOffsetsNameTheFile) {
  test::ScratchDir dir("offsets");
  for (const char* offsets : {"null", "\"0\"", "[0, \"8\"]", "[-4, 8]"}) {
    const std::string header =
        std::string("{\"a\":{\"dtype\":\"F32\",\"shape\":[2],\"data_offsets\":") + offsets + "}}";
    std::string bytes(8, '\0');
    for (int i = 0; i < 8; ++i) bytes[i] = char(uint64_t(header.size()) >> (8 * i));
    bytes += header + std::string(8, '\0');
    const std::string path = dir / "o.safetensors";
    std::filesystem::remove(path);
    io::write_file_atomically(path, bytes, io::Existing::refuse);
    const std::string e = error_of([&] { io::read_safetensors(path); });
    EXPECT_NE(e.find(path), std::string::npos) << offsets << ": " << e;
    EXPECT_NE(e.find("entry 'a'"), std::string::npos) << offsets << ": " << e;
  }
}

// A minimal log: groups with the given names, each with `points` zero points, and a digit-named dataset.
void write_log_named(const std::string& path, const std::vector<std::string>& groups, hsize_t declared_points = 0) {
  const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  for (const auto& name : groups) {
    const hid_t g = H5Gcreate2(f, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    const hsize_t dims[2] = {declared_points, 3}, pd[2] = {4, 4};
    const hid_t s = H5Screate_simple(2, dims, nullptr), ps = H5Screate_simple(2, pd, nullptr);
    const hid_t d = H5Dcreate2(g, "lidar", H5T_IEEE_F32LE, s, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);  // never written
    const hid_t p = H5Dcreate2(g, "pose", H5T_IEEE_F32LE, ps, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    const float eye[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    H5Dwrite(p, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, eye);
    H5Dclose(p), H5Dclose(d), H5Sclose(s), H5Sclose(ps), H5Gclose(g);
  }
  const hsize_t one = 1;
  const hid_t s = H5Screate_simple(1, &one, nullptr);
  H5Dclose(H5Dcreate2(f, "12345", H5T_IEEE_F32LE, s, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));  // not a frame
  H5Sclose(s);
  H5Fclose(f);
}

TEST(HardeningTest, FrameNamesSortByValueAndOnlyGroupsAreFrames) {
  test::ScratchDir dir("names");
  write_log_named(dir / "a.h5", {"999", "0100", "T", "0T", "1000"});
  const io::LogReader r(dir / "a.h5");
  EXPECT_EQ(r.frames(), (std::vector<std::string>{"0100", "999", "1000"}));
  write_log_named(dir / "b.h5", {"100", "0100"});
  EXPECT_NE(error_of([&] { io::LogReader(dir / "b.h5"); }).find("same timestamp"), std::string::npos);
}

TEST(HardeningTest, DeclaredSizesAreCheckedBeforeAllocating) {
  test::ScratchDir dir("sizes");
  write_log_named(dir / "big.h5", {"1", "2"}, 400000000);  // [400M, 3] declared in a file of a few KiB
  const io::LogReader r(dir / "big.h5");
  const std::string e = error_of([&] { r.read(0); });
  EXPECT_NE(e.find("more than the file could hold"), std::string::npos) << e;
  write_log_named(dir / "huge.h5", {"1"}, hsize_t(1e12));
  const io::LogReader h(dir / "huge.h5");
  EXPECT_NE(error_of([&] { h.read(0); }).find("dataset 'lidar'"), std::string::npos);
}

}  // namespace
}  // namespace flow4d
