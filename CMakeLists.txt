cmake_minimum_required(VERSION 3.25)
project(flow4d_vk VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
# Every symbol hidden unless a public header marks it FLOW4D_API (include/flow4d/export.h): the libraries
# export their public interface and nothing of the implementation.
set(CMAKE_C_VISIBILITY_PRESET hidden)
set(CMAKE_CXX_VISIBILITY_PRESET hidden)
set(CMAKE_VISIBILITY_INLINES_HIDDEN ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Off by default: a binary built with -march=native may not run on another machine of the same fleet.
option(FLOW4D_NATIVE "Compile for this machine's instruction set (-march=native)" OFF)
# Tests, benchmarks and the Python module only when flow4d is the project being built, not a subproject.
option(FLOW4D_BUILD_TESTS "Build the GoogleTest suite" ${PROJECT_IS_TOP_LEVEL})
option(FLOW4D_BUILD_BENCH "Build the Google Benchmark binary" ${PROJECT_IS_TOP_LEVEL})
# Where tests and benchmarks look for optional data that cannot ship with the code (the AV2 sample, in
# data/av2_sample/); without it those tests skip and say so.
set(FLOW4D_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH "optional test data (data/av2_sample/)")
option(FLOW4D_FUZZ "Build the libFuzzer harnesses (clang; see scripts/fuzz.sh)" OFF)
option(FLOW4D_KEEP_VULKAN_LIBRARIES "Never unload the Vulkan driver and layers (sanitizer builds: scripts/sanitize.sh)" OFF)
option(FLOW4D_BUILD_PYTHON "Build the Python module (needs pybind11-dev)" ${PROJECT_IS_TOP_LEVEL})

# Warping and voxel assignment must match the GPU bit for bit (docs/model.md sections 1-2):
# no contraction of a*b+c into FMA anywhere in our own code.
add_compile_options(-Wall -Wextra -Wno-missing-field-initializers -ffp-contract=off)
# GCC 12's libstdc++ inlines "literal" + std::string into a memcpy it cannot prove disjoint and warns of
# an overlap of exabytes at a negative offset (GCC bug 105329 and its kin), at every such concatenation.
# GCC 13 no longer does; rewriting each concatenation for one compiler version's false positive is not
# worth it.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_GREATER_EQUAL 12 AND
   CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  add_compile_options(-Wno-restrict)
endif()
if(FLOW4D_NATIVE)
  add_compile_options(-march=native)
endif()

find_package(Vulkan REQUIRED)          # headers only; the loader is opened by volk at run time
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(OpenMP REQUIRED)          # Eigen's GEMM in the CPU reference uses every core through OpenMP
find_program(GLSLANG_VALIDATOR glslangValidator REQUIRED)

# volk ships as a single source in Debian's libvulkan-volk-dev (no CMake package).
find_path(VOLK_INCLUDE_DIR volk.h REQUIRED)
find_file(VOLK_SOURCE volk.c PATHS ${VOLK_INCLUDE_DIR} NO_DEFAULT_PATH REQUIRED)
# An object library: its code goes into libflow4d once, and everything in the tree uses that one copy of
# the loader's function pointers.
add_library(volk OBJECT ${VOLK_SOURCE})
target_include_directories(volk PUBLIC ${VOLK_INCLUDE_DIR})
target_compile_definitions(volk PUBLIC VK_NO_PROTOTYPES)
target_link_libraries(volk PUBLIC Vulkan::Headers ${CMAKE_DL_LIBS})
set_target_properties(volk PROPERTIES C_STANDARD 11 COMPILE_OPTIONS "-w")

include(GNUInstallDirs)
# Installed binaries find the installed libraries beside them, wherever the prefix is.
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

add_subdirectory(shaders)    # -> flow4d_shaders: every shaders/*.comp as embedded SPIR-V
add_subdirectory(host_ref)   # -> flow4d_host_ref: the CPU definition of every op
add_subdirectory(src)        # -> flow4d::flow4d (the engine), flow4d::tools (file formats, metrics) and the flow4d command
include(cmake/install.cmake) # -> the installable CMake package

if(FLOW4D_BUILD_PYTHON)
  add_subdirectory(python)     # -> the flow4d Python module (before tests/, which runs its pytest suite)
endif()
if(FLOW4D_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FLOW4D_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(FLOW4D_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

