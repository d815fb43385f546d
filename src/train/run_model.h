#pragma once
// The model a training run trains (src/train/trainer.h's TrainRun): Flow4D of a block type or DeltaFlow of
// some widths and depths, fresh from seeded random weights or from a weights file, on the grid of the
// options or of that file. Settled once, when the run starts, before any log is read.
#include <map>
#include <string>

#include "core/tensor.h"
#include "train/trainer.h"

namespace flow4d::train {

// Throws unless `model` is empty or one of model::model_names().
void check_model_name(const std::string& model);

// The weights a run starts from. Sets o.config's model, block (Flow4D) or DeltaFlow options from the options
// (a fresh run) or from --init's metadata, refusing options of the other model or options that contradict
// the file; then the grid (--init's) and the voxel size (--voxel-size).
core::TensorMap initial_weights(TrainRun& o);

// What of the model a run's description (its checkpoint's `run.*`, its weights' `train.*`) records: Flow4D's
// block as it always has, DeltaFlow's name (its options are in the model's own metadata).
void describe_model(const model::ModelConfig& config, std::map<std::string, std::string>& description);
// Whether a checkpoint's model is the run's: the same model with the same options.
bool same_model(const model::ModelConfig& a, const model::ModelConfig& b);

}  // namespace flow4d::train
