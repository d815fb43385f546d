#pragma once
// A named checkpoint tensor as stored: float32, row-major, in the checkpoint's own shape. The vocabulary
// between the weights files (io/safetensors) and the graph builder (model/graph).
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace flow4d::core {

struct RawTensor {
  std::vector<int64_t> shape;
  std::vector<float> data;
};
using TensorMap = std::map<std::string, RawTensor>;

}  // namespace flow4d::core
