// Writes the seed corpus of every fuzz harness with the project's own writers: small valid files of each
// format (and variant), so the fuzzers start from inputs that reach deep into each reader.
//   flow4d_fuzz_seeds DIR   -> DIR/safetensors, DIR/pcd, DIR/ply, DIR/bin, DIR/trajectory, DIR/h5, DIR/params, DIR/zip
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "formats/h5log.h"
#include "formats/point_cloud.h"
#include "formats/poses.h"
#include "io/safetensors.h"
#include "model/weights.h"
#include "synth/lidar_scene.h"
#include "tests/fuzz/params_input.h"

using namespace flow4d;
namespace fs = std::filesystem;

// The params harness's seeds: valid parameters (the defaults, a vehicle frame, no refinement, grids at the
// limits) with rigid poses, so that mutations start inside every check and reach the segmentation.
void write_params_seeds(const fs::path& dir, const std::vector<float>& xyz) {
  fuzz::ParamsInput in;
  in.xyz = xyz;
  in.pose = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  in.next_pose = {0.8f, -0.6f, 0, 2.5f, 0.6f, 0.8f, 0, -1, 0, 0, 1, 0.1f, 0, 0, 0, 1};  // a turn and a move
  auto write = [&](const char* name) { std::ofstream(dir / name, std::ios::binary) << fuzz::params_bytes(in); };
  write("defaults.bin");
  in.ground.ground_z = 0;
  write("vehicle_frame.bin");
  in.ground.refine_cell = 0;
  write("no_refinement.bin");
  in.ground.segments = 512, in.ground.bin_size = 120.0f / 8192, in.ground.refine_cell = 0.118f;
  write("at_the_limits.bin");
}

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s DIR\n", argv[0]);
    return 2;
  }
  const fs::path dir = argv[1];
  for (const char* d : {"safetensors", "pcd", "ply", "bin", "trajectory", "h5", "params", "zip"})
    fs::create_directories(dir / d);
  io::PointCloud cloud;
  for (int i = 0; i < 20; ++i) {
    cloud.xyz.insert(cloud.xyz.end(), {float(i), float(-i) * 0.5f, -1.7f + 0.01f * float(i)});
    cloud.ground.push_back(uint8_t(i % 2));
  }
  auto fresh = [](const fs::path& p) {
    fs::remove(p);
    return p.string();
  };
  io::write_pcd(fresh(dir / "pcd/a.pcd"), cloud, io::PcdData::Ascii);
  io::write_pcd(fresh(dir / "pcd/b.pcd"), cloud, io::PcdData::Binary);
  io::write_pcd(fresh(dir / "pcd/c.pcd"), cloud, io::PcdData::BinaryCompressed);
  io::write_ply(fresh(dir / "ply/a.ply"), cloud, false);
  io::write_ply(fresh(dir / "ply/b.ply"), cloud, true);
  io::write_kitti_bin(fresh(dir / "bin/a.bin"), {cloud.xyz, {}});
  std::vector<io::TimedPose> poses;
  for (int i = 0; i < 3; ++i) poses.push_back({1.5 + i, {1, 0, 0, double(i), 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}});
  io::write_tum_trajectory(fresh(dir / "trajectory/tum.txt"), poses);
  std::ofstream(dir / "trajectory/kitti.txt") << "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0.5 0 1 0 0 0 0 1 1.25\n";
  std::ofstream(dir / "trajectory/calib.txt") << "P0: 1 0 0 0 0 1 0 0 0 0 1 0\nTr: 0 -1 0 0 0 0 -1 0 1 0 0 0\n";
  core::TensorMap small;
  small["embedder_4D.feature_net.pfn_layers.0.0.weight"] = {{2, 3}, {1, 2, 3, 4, 5, 6}};
  io::write_safetensors(fresh(dir / "safetensors/small.safetensors"), small,
                        model::metadata_for(model::ModelConfig{}, "seed"), true);
  std::vector<io::FrameData> frames(2);
  for (int f = 0; f < 2; ++f) {
    frames[f].timestamp = std::to_string(1000 + f);
    frames[f].lidar = cloud.xyz;
    frames[f].ground_mask = cloud.ground;
    frames[f].pose = {1, 0, 0, float(f), 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  }
  synth::write_log(fresh(dir / "h5/log.h5"), frames, true);
  {
    io::FlowWriter w(fresh(dir / "h5/flow.h5"), true, io::Inputs{});
    w.write("1000", std::vector<float>(cloud.xyz.size(), 0.5f), std::vector<uint8_t>(cloud.points(), 1));
    w.commit();
  }
  write_params_seeds(dir / "params", cloud.xyz);
  // A submission's entry names (log id / timestamp.feather), one per line, and names beyond ASCII.
  std::ofstream(dir / "zip/names.txt") << "0b1e0f33-2a4f-3a4e-9f4b-a6b0e0c5f2a1/315969629019741000.feather\n"
                                       << "log_a/1.feather\nÜnïcode/2.feather";
  std::printf("seeds written to %s\n", dir.c_str());
  return 0;
}
