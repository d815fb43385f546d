#include "bench/scene.h"

#include "host_ref/kernel_map.h"
#include "host_ref/voxelize.h"
#include "synth/lidar_scene.h"

namespace flow4d::bench {

std::vector<io::FrameData> lidar_frames(int frames, int beams, int azimuth_steps, unsigned seed) {
  synth::SceneOptions o = synth::SceneOptions::av2();
  o.frames = frames;
  o.beams = beams;
  o.azimuth_steps = azimuth_steps;
  o.seed = seed;
  o.max_range = 75.0f;  // reach the corners of the +-51.2 m range box
  return synth::make_scene(o);
}

std::vector<io::FrameData> merged_lidar_frames(int frames, int beams, int azimuth_steps,
                                               std::initializer_list<unsigned> seeds) {
  std::vector<io::FrameData> out;
  for (unsigned seed : seeds) {
    std::vector<io::FrameData> f = lidar_frames(frames, beams, azimuth_steps, seed);
    if (out.empty()) {
      out = std::move(f);
      continue;
    }
    for (int t = 0; t < frames; ++t) out[t].lidar.insert(out[t].lidar.end(), f[t].lidar.begin(), f[t].lidar.end());
  }
  for (io::FrameData& o : out) {  // only the points are merged: drop the per-point labels of the first scene
    o.ground_mask.clear();
    o.flow.clear();
    o.flow_is_valid.clear();
    o.flow_category_indices.clear();
    o.instance.clear();
  }
  return out;
}

std::vector<core::SiteSet> scene_levels(const std::vector<io::FrameData>& frames) {
  core::VoxelSpec spec;
  spec.frames = uint32_t(frames.size());
  std::vector<core::FramePoints> input;
  for (size_t t = 0; t < frames.size(); ++t)
    input.push_back({frames[t].lidar, core::Transform::identity(), uint32_t(t)});
  std::vector<core::SiteSet> levels = {ref::voxelize(input, spec).sites};
  for (int l = 0; l < 4; ++l)
    levels.push_back(
        ref::downsample(levels.back(), l < 3 ? core::KernelShape{{2, 2, 2, 1}} : core::KernelShape{{2, 2, 1, 1}}).out);
  return levels;
}

}  // namespace flow4d::bench
