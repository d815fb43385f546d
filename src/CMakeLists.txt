find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(PNG REQUIRED)

configure_file(${PROJECT_SOURCE_DIR}/include/flow4d/version.h.in ${PROJECT_BINARY_DIR}/include/flow4d/version.h @ONLY)

# What code inside this repository may include beyond the public headers: src/ and host_ref/, Eigen,
# volk. Consumers of the installed package never see it.
add_library(flow4d_internal INTERFACE)
target_include_directories(flow4d_internal INTERFACE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR})
target_link_libraries(flow4d_internal INTERFACE Eigen3::Eigen Vulkan::Headers)
target_include_directories(flow4d_internal INTERFACE ${VOLK_INCLUDE_DIR})
target_compile_definitions(flow4d_internal INTERFACE VK_NO_PROTOTYPES)
if(FLOW4D_KEEP_VULKAN_LIBRARIES)
  target_compile_definitions(flow4d_internal INTERFACE FLOW4D_KEEP_VULKAN_LIBRARIES)
endif()

# flow4d::flow4d, the engine: the public API (api/), the model core (model/), the Vulkan runtime (vk/),
# one host wrapper per shader family (ops/), site sets (sparse/), the CPU reference (host_ref/) and the
# embedded shaders. Links nothing a user must install beyond the C++ runtime: the Vulkan loader is
# opened at run time.
add_library(flow4d SHARED
  core/sparse.cpp
  core/voxel_spec.cpp
  core/rigid.cpp
  api/model.cpp
  api/engine.cpp
  api/predict_log.cpp
  api/ground.cpp
  vk/check.cpp
  vk/instance.cpp
  vk/context.cpp
  vk/buffer.cpp
  vk/buffer_pool.cpp
  vk/kernel.cpp
  vk/sequence.cpp
  vk/pipeline_cache.cpp
  ops/axpy.cpp
  ops/scan.cpp
  ops/tail_fill.cpp
  ops/sort.cpp
  ops/unique_runs.cpp
  ops/voxelize.cpp
  ops/hash_table.cpp
  ops/kernel_map.cpp
  ops/occupancy_bitmap.cpp
  ops/pooling_map.cpp
  ops/conv_order.cpp
  ops/sparse_conv.cpp
  ops/rows.cpp
  ops/vfe.cpp
  ops/point_head.cpp
  ops/ground_segmentation.cpp
  sparse/site_set.cpp
  io/safetensors.cpp
  io/output_path.cpp
  io/cache_dir.cpp
  model/graph.cpp
  model/graph_builder.cpp
  model/graph_blocks.cpp
  model/conv_tuning.cpp
  model/window_input.cpp
  model/network.cpp
  model/weights.cpp
  model/profile.cpp
  model/slot_plan.cpp
  model/vulkan_network.cpp
  model/layer_check.cpp
  cpu/network.cpp
  cpu/network_work.cpp
  cpu/conv.cpp
  cpu/row_gemm.cpp
  cpu/row_gemm_avx2.cpp
  cpu/map_pairs.cpp
  cpu/voxelize.cpp
  cpu/kernel_map.cpp
  cpu/vfe.cpp
  cpu/point_head.cpp
  cpu/heap_reuse.cpp
)
add_library(flow4d::flow4d ALIAS flow4d)
target_include_directories(flow4d PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(flow4d PRIVATE flow4d_internal volk flow4d_shaders flow4d_host_ref Threads::Threads
  nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
set_target_properties(flow4d PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})

# flow4d::tools: file formats (OpenSceneFlow .h5, PNG), the metrics, generated scenes, pictures and the
# device checks. Kept apart so that the engine links no HDF5 or libpng.
add_library(flow4d_tools SHARED
  api/opensceneflow.cpp
  api/metrics.cpp
  api/train.cpp
  api/sweeps.cpp
  api/dataset.cpp
  io/h5log.cpp
  io/log_results.cpp
  io/lzf.cpp
  io/point_cloud.cpp
  io/pcd.cpp
  io/ply.cpp
  io/poses.cpp
  io/npy.cpp
  io/png.cpp
  check/device_check.cpp
  synth/lidar_scene.cpp
  synth/movers.cpp
  eval/metrics.cpp
  eval/evaluate_log.cpp
  eval/render.cpp
  eval/bev_annotations.cpp
  eval/submission.cpp
  io/zip.cpp
  train/sample.cpp
  train/time_reversal.cpp
  train/checkpoint.cpp
  train/trainer.cpp
  train/run_log.cpp
  train/curves.cpp
  train/shipped_weights.cpp
  train/grad_ops.cpp
  train/batch_norm.cpp
  train/point_layers.cpp
  train/network.cpp
  train/network_params.cpp
  train/network_conv.cpp
  train/network_conv_avx2.cpp
  train/deflow_loss.cpp
  train/adam.cpp
)
add_library(flow4d::tools ALIAS flow4d_tools)
include(GNUInstallDirs)
target_compile_definitions(flow4d_tools PRIVATE FLOW4D_ARROW_SOURCE_DIR="${PROJECT_SOURCE_DIR}/tools/arrow"
  FLOW4D_ARROW_INSTALL_DIR="${CMAKE_INSTALL_FULL_DATADIR}/flow4d/arrow"
  FLOW4D_WEIGHTS_SOURCE_DIR="${PROJECT_SOURCE_DIR}/tools/weights"
  FLOW4D_WEIGHTS_INSTALL_DIR="${CMAKE_INSTALL_FULL_DATADIR}/flow4d/weights")
target_link_libraries(flow4d_tools PUBLIC flow4d PRIVATE flow4d_internal nlohmann_json::nlohmann_json HDF5::HDF5 PNG::PNG)
set_target_properties(flow4d_tools PROPERTIES EXPORT_NAME tools VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})

add_executable(flow4d_cli
  cli/main.cpp
  cli/devices_command.cpp
  cli/selftest_command.cpp
  cli/infer_command.cpp
  cli/input_options.cpp
  cli/convert_command.cpp
  cli/weights_command.cpp
  cli/demo_command.cpp
  cli/eval_command.cpp
  cli/submit_command.cpp
  cli/train_command.cpp
  cli/tune_command.cpp
  cli/transform_command.cpp
)
set_target_properties(flow4d_cli PROPERTIES OUTPUT_NAME flow4d RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_link_libraries(flow4d_cli PRIVATE flow4d_tools flow4d_internal CLI11::CLI11)
