# The CPU reference: the definition every GPU op is held to. Clarity first; Eigen for the GEMMs.

# An object library, linked into libflow4d. flow4d_cpu (the CPU executor) implements model/network.h's
# executor interface; every other file is the definition of one op and knows nothing of the model.
add_library(flow4d_host_ref OBJECT
  axpy.cpp
  primitives.cpp
  sparse.cpp
  voxelize.cpp
  voxelize_fast.cpp
  kernel_map.cpp
  kernel_map_fast.cpp
  conv_tiles.cpp
  sparse_conv.cpp
  map_pairs.cpp
  row_gemm.cpp
  row_gemm_avx2.cpp
  point_features.cpp
  point_head.cpp
  point_head_fast.cpp
  vfe_fast.cpp
  ground_segmentation.cpp
  flow4d_cpu.cpp
  heap_reuse.cpp
  train/grad_ops.cpp train/batch_norm.cpp train/point_layers.cpp
  train/network.cpp train/network_params.cpp train/network_conv.cpp train/network_conv_avx2.cpp
  train/deflow_loss.cpp train/adam.cpp
)
target_include_directories(flow4d_host_ref PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(flow4d_host_ref PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX)
# Convolutions are compared with a tolerance, not bit for bit, so they may fuse multiply-adds (the global
# -ffp-contract=off exists for warping and voxel assignment).
set_source_files_properties(sparse_conv.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=fast")
