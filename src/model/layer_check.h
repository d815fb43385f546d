#pragma once
// Comparing two executors' runs of the same input layer by layer (--check, selftest, the tests).
#include <string>
#include <vector>

#include "model/window_input.h"

namespace flow4d::model {

struct LayerDiff {
  std::string name;
  size_t values = 0;
  double max_abs = 0, max_rel = 0;  // rel: max |a - b| / max(1e-6, max |b|) over the layer
};
// `a` against the reference `b`, every layer both have, in the graph's order.
std::vector<LayerDiff> compare_layers(const ModelGraph& graph, const ModelOutput& a, const ModelOutput& b);
// Largest |a - b|; infinite when the sizes differ or only one side is NaN.
double max_abs_diff(const std::vector<float>& a, const std::vector<float>& b);

}  // namespace flow4d::model
