#pragma once
// Each backend's maker, for the registry (registry.cpp); callers use make_backend.
#include <memory>

#include "backend/backend.h"

namespace flow4d::backend {

std::unique_ptr<Backend> make_vulkan_backend(const model::ModelGraph& graph, const BackendOptions& options);
std::unique_ptr<Backend> make_cpu_backend(const model::ModelGraph& graph, const BackendOptions& options);
std::unique_ptr<Backend> make_pose_backend(const model::ModelGraph& graph, const BackendOptions& options);

// Ground segmentation by its CPU definition, timed into `profile` if given (the CPU and pose backends').
std::vector<uint8_t> segment_ground_on_cpu(std::span<const float> xyz, const GroundParams& params,
                                           model::Profile* profile);

}  // namespace flow4d::backend
