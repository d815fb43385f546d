#pragma once
// Benchmark inputs from the synthetic LiDAR generator (src/synth): site sets of every Flow4D level.
#include <initializer_list>
#include <vector>

#include "core/sparse.h"
#include "formats/h5log.h"

namespace flow4d::bench {

// Frames of a synthetic log with `beams` x `azimuth_steps` rays per sweep.
std::vector<io::FrameData> lidar_frames(int frames, int beams, int azimuth_steps, unsigned seed);

// Several scenes (one per seed, same ego path) overlaid frame by frame: a denser street, still LiDAR-like.
// Points only (labels dropped).
std::vector<io::FrameData> merged_lidar_frames(int frames, int beams, int azimuth_steps,
                                               std::initializer_list<unsigned> seeds);

// The level-1 site set of the frames stacked along t (0.2 m voxels, OpenSceneFlow's range), and the
// levels below it as Flow4D pools them: (2,2,2,1) three times, then (2,2,1,1).
std::vector<core::SiteSet> scene_levels(const std::vector<io::FrameData>& frames);

}  // namespace flow4d::bench
