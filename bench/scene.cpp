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

std::vector<ref::SiteSet> scene_levels(const std::vector<io::FrameData>& frames) {
  ref::VoxelSpec spec;
  spec.frames = uint32_t(frames.size());
  std::vector<ref::FramePoints> input;
  for (size_t t = 0; t < frames.size(); ++t) input.push_back({frames[t].lidar, ref::Transform::identity(), uint32_t(t)});
  std::vector<ref::SiteSet> levels = {ref::voxelize(input, spec).sites};
  for (int l = 0; l < 4; ++l)
    levels.push_back(ref::downsample(levels.back(), l < 3 ? ref::KernelShape{{2, 2, 2, 1}} : ref::KernelShape{{2, 2, 1, 1}}).out);
  return levels;
}

}  // namespace flow4d::bench
