# Compiles every shaders/*.comp to SPIR-V at build time and embeds it in flow4d_shaders.
#
# Each shader becomes its own header (glslangValidator --vn) and its own small translation unit, and a
# depfile records its #includes, so editing one shader recompiles that shader alone; a GLSL error stops the
# build with glslang's "ERROR: file:line: ..." message.
file(GLOB FLOW4D_SHADER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.comp)
set(gen ${CMAKE_CURRENT_BINARY_DIR}/generated)
file(MAKE_DIRECTORY ${gen})

set(unit_sources)
set(registry_decls "")
set(registry_rows "")
set(kernel_ids "")
foreach(src IN LISTS FLOW4D_SHADER_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  string(MAKE_C_IDENTIFIER ${name} ident)
  set(header ${gen}/${name}.spv.h)
  add_custom_command(
    OUTPUT ${header}
    COMMAND ${GLSLANG_VALIDATOR} --quiet --target-env vulkan1.2 -I${CMAKE_CURRENT_SOURCE_DIR}/common
            --vn flow4d_spv_${ident} --depfile ${gen}/${name}.d -o ${header} ${src}
    DEPENDS ${src}
    DEPFILE ${gen}/${name}.d
    COMMENT "glslang ${name}.comp"
    VERBATIM)
  set(unit ${gen}/${name}.spv.cpp)
  file(CONFIGURE OUTPUT ${unit} CONTENT
"// generated from shaders/${name}.comp
#include <cstddef>
#include <cstdint>
#include \"${name}.spv.h\"
namespace flow4d::shaders {
extern const uint32_t* const spv_${ident} = flow4d_spv_${ident};
extern const size_t spv_${ident}_words = sizeof(flow4d_spv_${ident}) / sizeof(uint32_t);
}
")
  set_source_files_properties(${unit} PROPERTIES OBJECT_DEPENDS ${header})
  list(APPEND unit_sources ${unit})
  string(APPEND registry_decls "extern const uint32_t* const spv_${ident};\nextern const size_t spv_${ident}_words;\n")
  string(APPEND registry_rows "    {\"${name}\", spv_${ident}, spv_${ident}_words},\n")
  string(APPEND kernel_ids "inline constexpr ShaderId ${ident}{\"${name}\"};\n")
endforeach()

set(registry ${gen}/registry.cpp)
file(CONFIGURE OUTPUT ${registry} CONTENT
"// generated: the table of embedded shaders
#include \"vk/shader_registry.h\"
namespace flow4d::shaders {
${registry_decls}
static const EmbeddedShader table[] = {
${registry_rows}};
std::span<const EmbeddedShader> all() { return {table, sizeof(table) / sizeof(table[0])}; }
}
")

# One identifier per shader (vk::Context::kernel takes them, not strings), so a misspelt kernel name is a
# compile error. file(CONFIGURE) rewrites the header only when the list of shaders changes.
file(CONFIGURE OUTPUT ${PROJECT_BINARY_DIR}/generated/shaders/kernel_ids.h CONTENT
"// generated from shaders/*.comp: the identifier of every embedded shader
#pragma once
#include \"vk/shader_registry.h\"
namespace flow4d::shaders {
${kernel_ids}}
")

add_library(flow4d_shaders OBJECT ${unit_sources} ${registry})
target_include_directories(flow4d_shaders PUBLIC ${PROJECT_SOURCE_DIR}/src PRIVATE ${gen})
