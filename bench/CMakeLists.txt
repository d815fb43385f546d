find_package(benchmark REQUIRED)

add_executable(flow4d_bench
  bench_main.cpp
  primitives_bench.cpp
  runtime_bench.cpp
  scene.cpp
  sparse_bench.cpp
  head_bench.cpp
  model_bench.cpp
  train_bench.cpp
)
target_include_directories(flow4d_bench PRIVATE ${PROJECT_SOURCE_DIR})
# OpenMP: Eigen's dense GEMM here uses both cores, as the CPU executor's (host_ref) does, so the two compare.
target_link_libraries(flow4d_bench PRIVATE flow4d_tools_static flow4d_internal benchmark::benchmark OpenMP::OpenMP_CXX)
target_compile_definitions(flow4d_bench PRIVATE FLOW4D_SHARED_DIR="${FLOW4D_SHARED_DIR}")
