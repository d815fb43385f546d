#pragma once
// The builder behind build_flow4d_graph and flow4d_tensor_shapes: one walk over the model's layout that
// either loads a checkpoint (every tensor checked against the shape the layout expects for it) or only
// declares the layout (no weights: every tensor's shape recorded, the graph's weights left zero). Because
// the same walk does both, the list of tensors a model has can never disagree with the model it builds.
// Internal to src/model.
#include <set>
#include <string>
#include <vector>

#include "model/graph.h"

namespace flow4d::model {

// A conv weight's stored shape: [out, k0, k1, k2, k3, in] in Flow4D's 4D checkpoints, [out, k0, k1, k2, in]
// in a 3D model's (DeltaFlow), whose kernels have k3 = 1.
std::vector<int64_t> conv_shape(uint32_t out, const KernelShape& k, uint32_t in, bool three_d = false);
std::string shape_str(const std::vector<int64_t>& s);

class GraphBuilder {
 public:
  // weights == nullptr declares the layout only.
  GraphBuilder(const ModelConfig& config, const TensorMap* weights);

  const ModelConfig& config() const { return g_.config; }
  int slot(const std::string& name, uint32_t channels, int level);
  uint32_t channels(const std::vector<int>& slots) const;

  // A checkpoint tensor of the shape the layout expects: nullptr when only declaring.
  const RawTensor* tensor(const std::string& key, const std::vector<int64_t>& shape);
  // A BatchNorm of n channels in eval mode as y = x * scale + shift (1 and 0 when declaring).
  void batch_norm(const std::string& prefix, size_t n, double eps, std::vector<float>& scale,
                  std::vector<float>& shift);
  // A Linear's [out, in] weight and [out] bias as an in x out matrix and a vector.
  void linear(const std::string& key, int64_t out, int64_t in, RowMatrix& w, std::vector<float>& b);

  struct Conv {
    std::string name;  // checkpoint module; its weight is [cout, kernel..., channels(inputs)]
    ConvStep::Map map = ConvStep::Map::Identity;
    KernelShape kernel;  // ignored for Identity
    int level = 0;
    std::vector<int> inputs;
    uint32_t cout = 0;
    std::string bn;                          // BatchNorm module, or none
    std::string out;                         // the output slot's name
    Activation act = Activation::LeakyReLU;  // after the BatchNorm (a conv without one has none)
    int residual = -1;                       // a slot added before the activation
    bool bias = false;                       // the conv has its own bias (`name.bias`), added before the BatchNorm
  };
  // Adds the step and its output slot; returns the slot.
  int conv(const Conv& c);
  // A step whose weights the model defines (ConvStep::fixed): `weights` is (K * Cin) x Cout, no BatchNorm.
  int fixed_conv(const Conv& c, const ConvWeights& weights);

  ModelGraph& graph() { return g_; }
  // Throws on a loaded tensor the layout did not ask for.
  void check_all_used() const;
  const std::map<std::string, std::vector<int64_t>>& shapes() const { return shapes_; }
  // The BatchNorm modules declared (for drawing plausible random statistics).
  const std::set<std::string>& batch_norms() const { return batch_norms_; }

 private:
  const TensorMap* w_;
  std::set<std::string> used_;
  std::map<std::string, std::vector<int64_t>> shapes_;
  std::set<std::string> batch_norms_;
  ModelGraph g_;
  ConvStep start_step(const Conv& c) const;
  int finish_step(ConvStep s, const Conv& c, const ConvWeights& full);
};

// Channel widths of one block: its input (all its input slots together), middle and output.
struct BlockChannels {
  uint32_t in, mid, out;
};

// Throws, naming the known types, unless `block` is one of block_types().
void check_block_type(const std::string& block);

// Adds one block of type `block` (one of block_types()) named `prefix` (e.g. "network_4D.STDB_1_1_1") on the
// sites of `level` reading the slots x (concatenated); returns its output slot. graph_blocks.cpp.
int add_block(GraphBuilder& b, const std::string& block, const std::string& prefix, const BlockChannels& ch, int level,
              const std::vector<int>& x);

// The walks of each model over a builder (graph.cpp: Flow4D; graph_deltaflow.cpp: DeltaFlow).
void walk_flow4d(GraphBuilder& b);
void walk_deltaflow(GraphBuilder& b);
// The point stage, Linear(9, 16, no bias) -> BN(eps 1e-3) -> ReLU, under `prefix` (the module holding
// pfn_layers), and the point head, Linear(32, 32) -> BN -> ReLU -> Linear(32, 3), under `prefix` (the
// module holding PPmodel_flow): the same in both models.
void add_vfe(GraphBuilder& b, const std::string& prefix);
void add_head(GraphBuilder& b, const std::string& prefix);

}  // namespace flow4d::model
