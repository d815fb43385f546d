#pragma once
// What a flow4d::Model holds: the graph every executor runs, and its description.
#include "flow4d/model.h"
#include "model/graph.h"
#include "core/hidden.h"

namespace flow4d {

struct FLOW4D_HIDDEN Model::Data {
  model::ModelGraph graph;
  ModelInfo info;
};

}  // namespace flow4d
