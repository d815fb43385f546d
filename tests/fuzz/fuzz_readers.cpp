// One libFuzzer harness per reader, and one for the parameters of ground segmentation and pose_flow, chosen
// at compile time by FLOW4D_FUZZ_TARGET (tests/fuzz/CMakeLists.txt).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "flow4d/ground.h"
#include "flow4d/metrics.h"
#include "formats/h5log.h"
#include "formats/point_cloud.h"
#include "formats/poses.h"
#include "formats/zip.h"
#include "io/safetensors.h"
#include "model/weights.h"
#include "tests/fuzz/fuzz_input.h"
#include "tests/fuzz/params_input.h"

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
#elif FLOW4D_FUZZ_TARGET == 7  // GroundParams and two poses from the bytes: a result or a flow4d::Error,
  // within the run's 512 MiB allocation cap and its time limit whatever the sizes ask for
  return fuzz::guarded([&] {
    const fuzz::ParamsInput in = fuzz::read_params_input({data, size});
    try {
      segment_ground(in.xyz, in.ground);
    } catch (const Error&) {}
    pose_flow(in.xyz, in.pose, in.next_pose);
  });
#elif FLOW4D_FUZZ_TARGET == 8  // zip entry names (log ids, frame names): each line one name; an archive written
  // holds only names that stay inside the folder it is extracted into
  return fuzz::guarded([&] {
    const std::string text(reinterpret_cast<const char*>(data), size);
    std::vector<io::ZipEntry> entries;
    const std::string& source = fuzz::scratch(".entry");
    std::ofstream(source, std::ios::trunc) << "x";
    for (size_t start = 0; start <= text.size() && entries.size() < 64;) {
      const size_t end = std::min(text.find('\n', start), text.size());
      entries.push_back({text.substr(start, end - start), source});
      start = end + 1;
    }
    const std::string& zip = fuzz::scratch(".zip");
    std::remove(zip.c_str());
    io::write_zip(zip, entries, io::Existing::replace);
    for (const io::ZipEntry& e : entries) {  // written: every part is a plain name
      if (e.name.empty() || e.name[0] == '/' || e.name.find('\\') != std::string::npos) std::abort();
      for (size_t s = 0, t; s <= e.name.size(); s = t + 1) {
        t = std::min(e.name.find('/', s), e.name.size());
        const std::string part = e.name.substr(s, t - s);
        if (part.empty() || part == "." || part == "..") std::abort();
      }
    }
  });
#else
#error "FLOW4D_FUZZ_TARGET must be 1..8"
#endif
}
