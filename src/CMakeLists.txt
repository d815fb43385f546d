find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(PNG REQUIRED)

# The engine: Vulkan runtime (vk/), one host wrapper per shader family (ops/).
add_library(flow4d STATIC
  vk/check.cpp
  vk/instance.cpp
  vk/context.cpp
  vk/buffer.cpp
  vk/buffer_pool.cpp
  vk/kernel.cpp
  vk/sequence.cpp
  ops/axpy.cpp
  ops/scan.cpp
  ops/sort.cpp
  ops/unique_runs.cpp
  ops/voxelize.cpp
  ops/hash_table.cpp
  ops/kernel_map.cpp
  ops/sparse_conv.cpp
  ops/rows.cpp
  sparse/site_set.cpp
  io/safetensors.cpp
  io/h5log.cpp
  io/output_path.cpp
  model/weights.cpp
  model/profile.cpp
  model/slot_plan.cpp
  model/flow4d_vulkan.cpp
  model/pipeline.cpp
  check/device_check.cpp
  synth/lidar_scene.cpp
  eval/metrics.cpp
  eval/evaluate_log.cpp
  eval/render.cpp
  io/png.cpp
)
target_include_directories(flow4d PUBLIC ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(flow4d PUBLIC volk flow4d_shaders flow4d_host_ref Threads::Threads nlohmann_json::nlohmann_json HDF5::HDF5 PNG::PNG)

add_executable(flow4d_cli
  cli/main.cpp
  cli/devices_command.cpp
  cli/selftest_command.cpp
  cli/infer_command.cpp
  cli/weights_command.cpp
  cli/demo_command.cpp
  cli/eval_command.cpp
)
set_target_properties(flow4d_cli PROPERTIES OUTPUT_NAME flow4d RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_link_libraries(flow4d_cli PRIVATE flow4d CLI11::CLI11)
