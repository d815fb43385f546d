#pragma once
// SPIR-V compiled from shaders/*.comp at build time and linked into the binary (shaders/CMakeLists.txt).
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

namespace flow4d::shaders {

// A shader by name, as the generated shaders/kernel_ids.h spells each one (shaders::axpy, ...).
struct ShaderId {
  const char* name;
};

struct EmbeddedShader {
  const char* name;  // file name without .comp
  const uint32_t* words;
  size_t word_count;
};

std::span<const EmbeddedShader> all();

}  // namespace flow4d::shaders
