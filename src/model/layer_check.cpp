#include "model/layer_check.h"

#include <cmath>

namespace flow4d::model {

std::vector<LayerDiff> compare_layers(const ModelGraph& graph, const ModelOutput& a, const ModelOutput& b) {
  std::vector<std::string> order = {"point features"};
  order.insert(order.end(), graph.slot_names.begin(), graph.slot_names.end());
  order.push_back("head hidden");
  order.push_back("residual flow");
  std::vector<LayerDiff> out;
  for (const auto& name : order) {
    auto ia = a.layers.find(name), ib = b.layers.find(name);
    if (ia == a.layers.end() || ib == b.layers.end()) continue;
    LayerDiff d{name, size_t(ib->second.size())};
    if (ia->second.rows() != ib->second.rows() || ia->second.cols() != ib->second.cols()) {
      d.max_abs = d.max_rel = INFINITY;
    } else if (d.values) {
      d.max_abs = double((ia->second - ib->second).cwiseAbs().maxCoeff());
      d.max_rel = d.max_abs / std::max(1e-6, double(ib->second.cwiseAbs().maxCoeff()));
    }
    out.push_back(d);
  }
  return out;
}

double max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size()) return INFINITY;
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const double d = std::abs(double(a[i]) - double(b[i]));
    if (std::isnan(d)) {
      if (std::isnan(a[i]) != std::isnan(b[i])) return INFINITY;
      continue;
    }
    m = std::max(m, d);
  }
  return m;
}

}  // namespace flow4d::model
