find_package(HDF5 REQUIRED COMPONENTS C)
find_package(GTest REQUIRED)

add_executable(flow4d_tests
  gpu_test.cpp
  device_select_test.cpp
  vk_buffer_test.cpp
  vk_kernel_test.cpp
  pipeline_cache_test.cpp
  sparse_util.cpp
  primitives_test.cpp
  guessed_sizes_test.cpp
  command_reuse_test.cpp
  voxelize_test.cpp
  time_delta_test.cpp
  deltaflow_test.cpp
  point_head_test.cpp
  binding_limit_test.cpp
  kernel_map_test.cpp
  sparse_conv_test.cpp
  sparse_conv_half_test.cpp
  row_gemm_test.cpp
  conv_order_test.cpp
  model_bruteforce_test.cpp
  deltaflow_bruteforce_test.cpp
  model_test.cpp
  api_test.cpp
  point_cloud_files_test.cpp
  sweep_directory_test.cpp
  ground_segmentation_test.cpp
  hardening_test.cpp
  input_checks_test.cpp
  outputs_test.cpp
  engine_safety_test.cpp
  slot_plan_test.cpp
  device_check_test.cpp
  eval_test.cpp
  grad_test.cpp
  synth_variety_test.cpp
  train_test.cpp
  train_divergence_test.cpp
  time_reversal_test.cpp
  half_test.cpp
  train_network_test.cpp
  deltaflow_train_test.cpp
  block_variants_test.cpp
  conv_tuning_test.cpp
  train_step_test.cpp
  shipped_weights_test.cpp
)
target_include_directories(flow4d_tests PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(flow4d_tests PRIVATE flow4d_tools_static flow4d_internal HDF5::HDF5 GTest::gtest GTest::gtest_main OpenMP::OpenMP_CXX)
target_compile_definitions(flow4d_tests PRIVATE
  FLOW4D_CLI_PATH="$<TARGET_FILE:flow4d_cli>"
  FLOW4D_SHARED_DIR="${FLOW4D_SHARED_DIR}")
add_dependencies(flow4d_tests flow4d_cli)

include(GoogleTest)
# Every test runs with the validation layer (the fixtures ask for it); FLOW4D_VALIDATION covers the CLI too.
gtest_discover_tests(flow4d_tests
  PROPERTIES ENVIRONMENT "FLOW4D_VALIDATION=1"
  DISCOVERY_TIMEOUT 60)

# The CPU executor on Eigen's conv kernels, as on a processor without AVX2 (host_ref/row_gemm.h): the other
# tests take the AVX2 kernels wherever the machine has them, so these keep the portable path covered end to
# end (the GPU against it, brute force against it, and a training run that lowers its loss and resumes bitwise).
add_test(NAME cpu_executor_eigen_kernels
  COMMAND flow4d_tests "--gtest_filter=ModelGpuTest.FiveFrameGeneratedLogMatchesTheCpu:ModelGpuTest.Av2SampleTwoFrameModelMatchesTheCpu:ModelBruteForceTest.*:DeltaFlowBruteForceTest.*:ApiTest.VulkanMatchesCpuAndReportsCheckAndStages:TrainTest.ATinyModelLowersItsLoss:TrainTest.AResumedRunMatchesAnUninterruptedOneBitwise:RowGemmTest.*")
set_tests_properties(cpu_executor_eigen_kernels PROPERTIES TIMEOUT 600
  ENVIRONMENT "FLOW4D_VALIDATION=1;FLOW4D_CPU_KERNELS=eigen")

# The checkpoint converter against real torch.save output (skipped, exit 77, without python3-torch).
add_test(NAME checkpoint_converter
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/checkpoint_test.py $<TARGET_FILE:flow4d_cli>
          ${PROJECT_SOURCE_DIR}/tools/convert_checkpoint.py)
set_tests_properties(checkpoint_converter PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)

# The installed package: headers on their own, the example built against it, its flow equal to infer's.
add_test(NAME install_and_example
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} ${CMAKE_CXX_COMPILER})
set_tests_properties(install_and_example PROPERTIES TIMEOUT 600 ENVIRONMENT "FLOW4D_VALIDATION=1")

# The Python module (pytest from Debian's python3-pytest) against the flow4d command.
if(TARGET flow4d_python)
  add_test(NAME python_module
    COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(python_module PROPERTIES TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;FLOW4D_CLI=$<TARGET_FILE:flow4d_cli>;FLOW4D_VALIDATION=1")
endif()

# A dataset split into shards (GNU parallel) and resumed after SIGKILL gives the files one process writes.
add_test(NAME dataset_shards_and_resume COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/shard_test.sh $<TARGET_FILE:flow4d_cli>)
set_tests_properties(dataset_shards_and_resume PROPERTIES TIMEOUT 600)

# A full disk: every writing command fails cleanly (skips without root or tmpfs, exit 77).
add_test(NAME full_disk_fault_injection COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/full_disk_test.sh $<TARGET_FILE:flow4d_cli>)
set_tests_properties(full_disk_fault_injection PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)

# The layer rule (scripts/check_layers.py) on the sources, and refusals of planted upward includes and of a
# docs/architecture.md that disagrees with the sources.
add_test(NAME layer_rule COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/layer_rule_test.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(layer_rule PROPERTIES TIMEOUT 120)
