#pragma once
// The safetensors format: an 8-byte little-endian header length, a JSON header naming each tensor's dtype,
// shape and byte range, then the raw data. Read with every offset checked (a truncated or corrupt file is
// an error that says so, never a crash).
#include <cstdint>
#include <map>
#include <string>

#include "core/tensor.h"

namespace flow4d::io {

struct SafetensorsFile {
  core::TensorMap tensors;                      // float32 tensors (float16 ones widened)
  std::map<std::string, std::string> metadata;  // "__metadata__"
  std::map<std::string, std::string> skipped;   // name -> dtype of tensors that are not float32
};

SafetensorsFile read_safetensors(const std::string& path);
// Writes the tensors (as float32, or rounded to float16 when `half`) and metadata; refuses to replace an
// existing file unless `overwrite`.
void write_safetensors(const std::string& path, const core::TensorMap& tensors,
                       const std::map<std::string, std::string>& metadata, bool overwrite = false, bool half = false);

}  // namespace flow4d::io
