#pragma once
// Synthetic LiDAR logs, deterministic by seed: a spinning multi-beam sensor on an ego vehicle driving
// along a road, ray cast against the ground, two building facades, tree crowns, poles, parked cars, and
// moving cars, box trucks, cyclists and pedestrians (rigid boxes translating at constant velocity).
// Each frame comes with its pose, ground mask, ground-truth flow (total, ego motion included) and AV2
// category per point, in the OpenSceneFlow layout (io::FrameData). SceneOptions::variety draws a far more
// varied scene for training (synth/movers.h).
#include <cstdint>
#include <string>
#include <vector>

#include "formats/h5log.h"

namespace flow4d::synth {

struct SceneOptions {
  int frames = 5;
  int beams = 32;
  double elevation_min = -25.0, elevation_max = 15.0;  // vertical field of view, degrees
  int azimuth_steps = 1800;                            // per beam and sweep
  float max_range = 60.0f;
  float ego_speed = 8.0f;  // m/s along x
  int moving_cars = 6;
  uint32_t seed = 1;
  // A varied scene (synth/movers.h): ego speed and sway, traffic of every class (braking, accelerating,
  // turning), parked cars, poles, trees, range noise and dropout, all drawn from the seed; ego_speed and
  // moving_cars are then not used. Off: the scene above, the same bytes as before the switch existed.
  bool variety = false;
  // With variety: the number of pedestrians times this (training data richer in slow movers, which the
  // loss weighs by their few points and small errors). 1 draws exactly the scene it drew before.
  double pedestrian_scale = 1.0;
  // With variety: traffic keeps to the right or to the left, a coin per scene, and the road's layout does
  // not say which (the ego's lateral offset drawn on either side, both lanes as far from the centre
  // line). Off, traffic always keeps to the right with the ego 0.3 m left of the centre, a cue a network
  // can take the direction of motion from (docs/training.md, "Not done yet"); off draws the old scene.
  bool either_side = false;
  // With variety: half the moving egos drive backwards along the road (reverse gear, still facing +x), as
  // the ego of a log read backwards in time does. Otherwise every moving ego drives forward, and its own
  // motion can tell a forward window from a reversed one (docs/training.md, "Not done yet"); off draws
  // the old scene.
  bool reversing_ego = false;
  static SceneOptions tiny();  // a few thousand points per frame, for tests
  static SceneOptions av2();   // about 100 k points per frame within 51.2 m
};

// Frames at 10 Hz; timestamps in ns from 315966265259836000 (an AV2-like epoch).
std::vector<io::FrameData> make_scene(const SceneOptions& options);

// Marks frames k - 1, 2k - 1, ... (each with a successor) as evaluated, the way a test split does: an
// eval_mask holding the points within `radius` of the sensor in x-y.
void add_eval_masks(std::vector<io::FrameData>& frames, int every, float radius);

// Clears a frame's ground-truth fields (flow, validity, categories, instances), as for a log's last frame.
void drop_ground_truth(io::FrameData& f);

// Writes frames in the OpenSceneFlow .h5 layout; refuses to replace a file unless `force`. A per-point field
// a frame lacks (empty) is not written; one whose length does not match the points is refused.
void write_log(const std::string& path, const std::vector<io::FrameData>& frames, bool force);

}  // namespace flow4d::synth
