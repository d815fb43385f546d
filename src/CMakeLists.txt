find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(PNG REQUIRED)

configure_file(${PROJECT_SOURCE_DIR}/include/flow4d/version.h.in ${PROJECT_BINARY_DIR}/include/flow4d/version.h @ONLY)

# What code inside this repository may include beyond the public headers: src/ and host_ref/, Eigen,
# volk. Consumers of the installed package never see it.
add_library(flow4d_internal INTERFACE)
# ${PROJECT_BINARY_DIR}/generated holds shaders/kernel_ids.h (shaders/CMakeLists.txt).
target_include_directories(flow4d_internal INTERFACE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}
  ${PROJECT_BINARY_DIR}/generated)
target_link_libraries(flow4d_internal INTERFACE Eigen3::Eigen Vulkan::Headers)
target_include_directories(flow4d_internal INTERFACE ${VOLK_INCLUDE_DIR})
target_compile_definitions(flow4d_internal INTERFACE VK_NO_PROTOTYPES)
if(FLOW4D_KEEP_VULKAN_LIBRARIES)
  target_compile_definitions(flow4d_internal INTERFACE FLOW4D_KEEP_VULKAN_LIBRARIES)
endif()

# flow4d::flow4d, the engine. Each folder below is in exactly one library (docs/architecture.md, "Folders
# and libraries"). The engine links nothing a user must install beyond the C++ runtime: the Vulkan loader
# is opened at run time.
set(FLOW4D_ENGINE_FOLDERS core io vk ops sparse model cpu backend api)
foreach(folder IN LISTS FLOW4D_ENGINE_FOLDERS)
  file(GLOB folder_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*.cpp)
  list(APPEND FLOW4D_ENGINE_SOURCES ${folder_sources})
endforeach()
# Compiled once, hidden (the top-level CMakeLists.txt): into libflow4d, which exports only what the public
# headers mark FLOW4D_API, and into flow4d_engine_static, the same objects as an archive for the code that
# uses the engine's internals (the tools library, tests, benchmarks). Linking an OBJECT library directly
# puts its objects in the target.
add_library(flow4d_engine_objects OBJECT ${FLOW4D_ENGINE_SOURCES})
target_include_directories(flow4d_engine_objects PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>)
target_link_libraries(flow4d_engine_objects PUBLIC flow4d_internal volk flow4d_host_ref Threads::Threads
  nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
set(FLOW4D_ENGINE_OBJECT_LIBRARIES flow4d_engine_objects volk flow4d_shaders flow4d_host_ref)

add_library(flow4d SHARED)
add_library(flow4d::flow4d ALIAS flow4d)
target_include_directories(flow4d PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(flow4d PRIVATE ${FLOW4D_ENGINE_OBJECT_LIBRARIES} Threads::Threads OpenMP::OpenMP_CXX ${CMAKE_DL_LIBS})
target_link_options(flow4d PRIVATE -Wl,--version-script=${PROJECT_SOURCE_DIR}/cmake/exports.map)
set_property(TARGET flow4d APPEND PROPERTY LINK_DEPENDS ${PROJECT_SOURCE_DIR}/cmake/exports.map)
set_target_properties(flow4d PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})

# flow4d::tools: file formats (OpenSceneFlow .h5, point clouds, PNG, zip), the metrics, generated scenes,
# training and the device checks. Kept apart so that the engine links no HDF5, libpng or optimizer.
set(FLOW4D_TOOLS_FOLDERS formats eval synth train check tools)
foreach(folder IN LISTS FLOW4D_TOOLS_FOLDERS)
  file(GLOB folder_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*.cpp)
  list(APPEND FLOW4D_TOOLS_SOURCES ${folder_sources})
endforeach()
add_library(flow4d_engine_static STATIC)
target_link_libraries(flow4d_engine_static PUBLIC ${FLOW4D_ENGINE_OBJECT_LIBRARIES} Threads::Threads OpenMP::OpenMP_CXX
  ${CMAKE_DL_LIBS})

# The tools' objects, hidden too: into libflow4d_tools, which takes the engine's public API from libflow4d
# and the internals it uses (training's network, the device checks) from the archive, as its own hidden
# copy; and into flow4d_tools_static, for tests and benchmarks.
add_library(flow4d_tools_objects OBJECT ${FLOW4D_TOOLS_SOURCES})
target_compile_definitions(flow4d_tools_objects PRIVATE FLOW4D_ARROW_SOURCE_DIR="${PROJECT_SOURCE_DIR}/tools/arrow"
  FLOW4D_ARROW_INSTALL_DIR="${CMAKE_INSTALL_FULL_DATADIR}/flow4d/arrow"
  FLOW4D_WEIGHTS_SOURCE_DIR="${PROJECT_SOURCE_DIR}/tools/weights"
  FLOW4D_WEIGHTS_INSTALL_DIR="${CMAKE_INSTALL_FULL_DATADIR}/flow4d/weights")
target_link_libraries(flow4d_tools_objects PUBLIC flow4d_engine_objects nlohmann_json::nlohmann_json HDF5::HDF5 PNG::PNG)

add_library(flow4d_tools SHARED)
add_library(flow4d::tools ALIAS flow4d_tools)
target_link_libraries(flow4d_tools PUBLIC flow4d PRIVATE flow4d_tools_objects flow4d_engine_static HDF5::HDF5 PNG::PNG)
target_link_options(flow4d_tools PRIVATE -Wl,--version-script=${PROJECT_SOURCE_DIR}/cmake/exports.map)
set_property(TARGET flow4d_tools APPEND PROPERTY LINK_DEPENDS ${PROJECT_SOURCE_DIR}/cmake/exports.map)

add_library(flow4d_tools_static STATIC)
target_link_libraries(flow4d_tools_static PUBLIC flow4d_tools_objects flow4d_engine_static HDF5::HDF5 PNG::PNG)
set_target_properties(flow4d_tools PROPERTIES EXPORT_NAME tools VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})

file(GLOB FLOW4D_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
add_executable(flow4d_cli ${FLOW4D_CLI_SOURCES})
set_target_properties(flow4d_cli PROPERTIES OUTPUT_NAME flow4d RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
# The command links only the two public libraries, so it can use nothing but their public headers: CMake
# enforces the boundary (its own headers are found beside its sources).
target_link_libraries(flow4d_cli PRIVATE flow4d::flow4d flow4d::tools CLI11::CLI11)
