#pragma once
// The tiny training runs the train tests share: a generated 3-frame log and a 2-frame run on it.
#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include "synth/lidar_scene.h"
#include "tests/scratch_dir.h"
#include "train/trainer.h"

namespace flow4d::test {

inline std::string tiny_log(const ScratchDir& dir, const std::string& name, uint32_t seed, int frames = 3) {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = frames;
  o.seed = seed;
  synth::write_log(dir / name, synth::make_scene(o), true);
  return dir / name;
}

inline train::TrainRun tiny_run(const ScratchDir& dir, const std::string& log, int64_t steps) {
  train::TrainRun o;
  o.train_logs = {log};
  o.config.voxels.frames = 2;
  o.steps = steps;
  o.out = dir / "w.safetensors";
  o.checkpoint_every = 3;
  o.force = true;
  return o;
}

// The steps a run's CSV records, in order.
inline std::vector<int64_t> recorded_steps(const std::string& csv_path) {
  std::ifstream csv(csv_path);
  std::vector<int64_t> steps;
  for (std::string line; std::getline(csv, line);)
    if (line.rfind("train,", 0) == 0) steps.push_back(std::stoll(line.substr(6)));
  return steps;
}

}  // namespace flow4d::test
