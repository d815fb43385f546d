#pragma once
// The `params` harness's input, in one place for the harness and its seeds: GroundParams (segments as a
// uint32, then the float fields in kGroundFloats' order), two row-major 4x4 poses as 32 floats, then up to
// kMaxPoints points as x y z floats; every number in the machine's byte order.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "flow4d/ground.h"
#include "tests/fuzz/fuzz_input.h"

namespace flow4d::fuzz {

inline constexpr float GroundParams::*kGroundFloats[] = {
    &GroundParams::bin_size,  &GroundParams::max_range,     &GroundParams::ground_z,   &GroundParams::max_start_offset,
    &GroundParams::max_slope, &GroundParams::max_fit_error, &GroundParams::max_step,   &GroundParams::max_gap,
    &GroundParams::threshold, &GroundParams::refine_cell,   &GroundParams::refine_band};
inline constexpr size_t kMaxPoints = 64;  // a few: the work that matters is the grids' set-up, not the points

struct ParamsInput {
  GroundParams ground;
  std::array<float, 16> pose{}, next_pose{};
  std::vector<float> xyz;
};

inline ParamsInput read_params_input(Bytes in) {
  ParamsInput p;
  p.ground.segments = in.take<uint32_t>();
  for (auto field : kGroundFloats) p.ground.*field = in.take<float>();
  for (float& v : p.pose) v = in.take<float>();
  for (float& v : p.next_pose) v = in.take<float>();
  while (in.left() >= 12 && p.xyz.size() < 3 * kMaxPoints)
    for (int a = 0; a < 3; ++a) p.xyz.push_back(in.take<float>());
  return p;
}

inline std::string params_bytes(const ParamsInput& p) {
  std::string out;
  auto put = [&](const auto& v) { out.append(reinterpret_cast<const char*>(&v), sizeof v); };
  put(p.ground.segments);
  for (auto field : kGroundFloats) put(p.ground.*field);
  for (float v : p.pose) put(v);
  for (float v : p.next_pose) put(v);
  for (float v : p.xyz) put(v);
  return out;
}

}  // namespace flow4d::fuzz
