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

model::Flow4DGraph load_graph(const std::string& path);
// The untrained stand-in: deterministic pseudo-random weights of the official shapes.
model::Flow4DGraph untrained_graph(const model::ModelConfig& config, uint32_t seed = 1);

}  // namespace flow4d::model
