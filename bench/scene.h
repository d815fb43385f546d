#pragma once
// LiDAR-like input for the benchmarks: sweeps of a spinning multi-beam sensor (about 1500 azimuth steps per
// beam, so more points mean more rings) over a ground plane, two building facades, tree crowns and parked
// cars, voxelized at 0.2 m exactly as the model does.
#include <vector>

#include "host_ref/sparse.h"
#include "host_ref/voxelize.h"

namespace flow4d::bench {

struct Scene {
  std::vector<std::vector<float>> frames;  // xyz per frame
  ref::VoxelSpec spec;
};

// `points_per_frame` points per sweep (Argoverse 2: about 100 k within range).
Scene lidar_scene(int frames, int points_per_frame, unsigned seed);

// The level-1 site set of a scene (frames stacked along t), and the levels below it as Flow4D pools them:
// (2,2,2,1) three times, then (2,2,1,1).
std::vector<ref::SiteSet> scene_levels(const Scene& scene);

}  // namespace flow4d::bench
