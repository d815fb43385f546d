// One libFuzzer harness per reader, chosen at compile time by FLOW4D_FUZZ_TARGET (tests/fuzz/CMakeLists.txt).
#include <cstddef>
#include <cstdint>

#include "formats/h5log.h"
#include "formats/point_cloud.h"
#include "formats/poses.h"
#include "io/safetensors.h"
#include "model/weights.h"
#include "tests/fuzz/fuzz_input.h"

using namespace flow4d;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
#if FLOW4D_FUZZ_TARGET == 1  // safetensors and the weights metadata, as Model::load reads them
  return fuzz::run(data, size, ".safetensors", [](const std::string& p) { model::load_graph(p); });
#elif FLOW4D_FUZZ_TARGET == 2
  return fuzz::run(data, size, ".pcd", [](const std::string& p) { io::read_pcd(p); });
#elif FLOW4D_FUZZ_TARGET == 3
  return fuzz::run(data, size, ".ply", [](const std::string& p) { io::read_ply(p); });
#elif FLOW4D_FUZZ_TARGET == 4
  return fuzz::run(data, size, ".bin", [](const std::string& p) { io::read_kitti_bin(p); });
#elif FLOW4D_FUZZ_TARGET == 5  // trajectories: TUM, KITTI poses, and the same text as a KITTI calibration
  return fuzz::run(data, size, ".txt", [](const std::string& p) {
    try {
      io::read_tum_trajectory(p);
    } catch (const Error&) {}
    try {
      io::read_kitti_calibration(p);
    } catch (const Error&) {}
    io::read_kitti_poses(p, "");
  });
#elif FLOW4D_FUZZ_TARGET == 6  // OpenSceneFlow logs and flow files (HDF5 itself is part of what runs)
  return fuzz::run(data, size, ".h5", [](const std::string& p) {
    io::LogReader log(p);
    for (size_t i = 0; i < log.frames().size() && i < 4; ++i) {
      log.read(i, true);
      try {
        io::read_flow(p, log.frames()[i]);
      } catch (const Error&) {}
    }
  });
#else
#error "FLOW4D_FUZZ_TARGET must be 1..6"
#endif
}
