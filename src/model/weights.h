#pragma once
// Loading a converted checkpoint: the model configuration from the safetensors metadata (never hard-coded,
// docs/model.md §2) and the Flow4D graph built from its tensors.
#include <string>

#include "model/graph.h"

namespace flow4d::model {

// Metadata keys written by tools/convert_checkpoint.py.
inline constexpr const char* kFormat = "flow4d-vk/1";

model::ModelConfig config_from_metadata(const std::map<std::string, std::string>& metadata, const std::string& path);
std::map<std::string, std::string> metadata_for(const model::ModelConfig& config, const std::string& source);

// The first value of `tensors` that no trained Flow4D has (NaN or Inf anywhere, a negative BatchNorm
// variance, a magnitude above 1e6), as "tensor 'NAME' value I (V) is ...", or "" when there is none. What
// load_graph refuses; the trainer holds every step's weights to it, so it never writes a file it would refuse.
std::string implausible_value(const TensorMap& tensors);

model::ModelGraph load_graph(const std::string& path);
// The untrained stand-in: deterministic pseudo-random weights of the official shapes.
model::ModelGraph untrained_graph(const model::ModelConfig& config, uint32_t seed = 1);

}  // namespace flow4d::model
