#pragma once
// What a flow4d::Model holds: the graph every executor runs, and its description.
#include "flow4d/model.h"
#include "model/graph.h"

namespace flow4d {

struct Model::Data {
  model::Flow4DGraph graph;
  ModelInfo info;
};

}  // namespace flow4d
