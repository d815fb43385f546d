#pragma once
// A training run's state on disk, so that a run stopped at any moment resumes where it was: the model's
// tensors (running statistics included), Adam's moments and step, and what the run was started with. One
// safetensors file, written under a temporary name and renamed, so a kill mid-write leaves the previous
// checkpoint whole.
#include <cstdint>
#include <map>
#include <string>

#include "train/adam.h"
#include "model/graph.h"
#include "core/tensor.h"

namespace flow4d::train {

struct Checkpoint {
  core::TensorMap weights;                 // the official checkpoint tensors
  train::AdamState<float> adam;            // moments keyed like the weights, each 1 x size
  int64_t step = 0;                        // steps done; the next step is this one
  std::map<std::string, std::string> run;  // what the run was started with (must match to resume)
  model::ModelConfig config;
};

void save_checkpoint(const std::string& path, const Checkpoint& c);
// Throws, naming the file, when it is not a checkpoint written by save_checkpoint.
Checkpoint load_checkpoint(const std::string& path);

}  // namespace flow4d::train
