#pragma once
// numpy's .npy format (version 1.0): a magic string, a Python-literal header with dtype, order and shape,
// padded so the data starts on a 64-byte boundary, then the raw little-endian data.
#include <cstdint>
#include <string>
#include <vector>

namespace flow4d::io {

// float32 rows x cols, and bool (one byte each) n: the whole file as bytes.
std::string npy_float32(const std::vector<float>& data, size_t rows, size_t cols);
std::string npy_bool(const std::vector<uint8_t>& data);

}  // namespace flow4d::io
