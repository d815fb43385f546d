# The CPU reference: the definition every GPU op is held to. Clarity first; Eigen for the GEMMs.

# An object library, linked into libflow4d. Each file is the definition of one op (or of the sparse
# vocabulary) and knows nothing of the model, the executors or training: plain loops and Eigen, no
# processor-specific kernels and no environment reads.
add_library(flow4d_host_ref OBJECT
  axpy.cpp
  primitives.cpp
  voxelize.cpp
  kernel_map.cpp
  conv_tiles.cpp
  sparse_conv.cpp
  point_features.cpp
  point_head.cpp
  ground_segmentation.cpp
  time_delta.cpp
)
target_include_directories(flow4d_host_ref PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(flow4d_host_ref PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX)
# Convolutions are compared with a tolerance, not bit for bit, so they may fuse multiply-adds (the global
# -ffp-contract=off exists for warping and voxel assignment).
set_source_files_properties(sparse_conv.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=fast")
