# The CPU reference: the definition every GPU op is held to. Clarity first; Eigen for the GEMMs.
add_library(flow4d_host_ref STATIC
  axpy.cpp
)
target_include_directories(flow4d_host_ref PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(flow4d_host_ref PUBLIC Eigen3::Eigen)
