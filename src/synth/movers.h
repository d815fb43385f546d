#pragma once
// The varied scenes of `flow4d synth --variety` (SceneOptions::variety), everything drawn from the seed:
// the ego's speed (0-20 m/s, standing still included) and a gentle sway of its heading; cars and box trucks
// in both directions and crossing at side streets, cyclists, pedestrians along and across the road; some of
// them braking or accelerating, some turning; parked cars, poles and trees as static occluders; Gaussian
// range noise and dropped returns. Every body is an oriented box whose pose follows a closed-form motion
// model, so each point's ground-truth flow is exact.
#include <array>
#include <cstdint>
#include <vector>

#include "formats/h5log.h"
#include "synth/lidar_scene.h"

namespace flow4d::synth {

struct Pose2 {  // a pose in the ground plane: position and heading (rad, from +x towards +y)
  double x = 0, y = 0, heading = 0;
};

// An oriented box standing on the ground (z from 0 to hgt), centred on its pose, `len` along its heading.
// Its speed changes linearly over the log, its heading at a constant rate; a static body has all three 0.
struct Mover {
  uint8_t category = 0;  // AV2 category index; 0 = static structure (poles, tree trunks), instance id 0
  double len = 1, wid = 1, hgt = 1;
  double t_ref = 0;  // seconds from the log's first frame; `ref` is the pose at that time
  Pose2 ref;
  double speed0 = 0, accel = 0;  // speed(t) = speed0 + accel * t, never negative within the log
  double yaw_rate = 0;           // rad/s
};

// The pose at time t (s from the first frame): heading ref.heading + yaw_rate (t - t_ref), position ref plus
// the integral of speed * (cos, sin)(heading) from t_ref to t, in closed form.
Pose2 mover_pose(const Mover& m, double t);

struct Crown {  // a tree's crown: a static sphere
  double x, y, z, r;
};

// The ego vehicle: x = direction speed t, y = offset + sway sin(2 pi t / period + phase), facing +x along its
// path: heading along its velocity when it drives forward (direction 1), against it in reverse gear (-1).
struct EgoPath {
  double speed = 0, sway = 0, period = 1, phase = 0;
  double direction = 1;
  double offset = 0.3;       // y of the path's centre
  Pose2 at(double t) const;  // the translation rounded to float, as the log's pose stores it
};

struct VarietyWorld {
  EgoPath ego;
  std::vector<Mover> bodies;  // a point on bodies[i] has instance id i + 1 when its category is not 0
  std::vector<Crown> crowns;
  double wall_y = 14;  // building facades at y = +-wall_y, open where a side street meets the road
  std::vector<std::array<double, 2>> streets;  // side streets: x from [0] to [1], walled beyond the facades
  double range_sigma = 0.02;                   // m, Gaussian noise on every return's range
  double dropout = 0.01;                       // fraction of returns lost
  bool keeps_left = false;  // traffic keeps to the left: the lane towards +x is at +y, cyclists ride on the left
  double ahead_lane_y = -3.2, oncoming_lane_y = 3.5;  // the lanes' centres (before each mover's jitter)
};

// The world of a varied scene, as make_scene draws it for `options` (its seed, frames and max_range).
VarietyWorld variety_world(const SceneOptions& options);

// make_scene for options.variety: frames in the layout and with the fields make_scene always writes.
std::vector<io::FrameData> make_variety_scene(const SceneOptions& options);

}  // namespace flow4d::synth
