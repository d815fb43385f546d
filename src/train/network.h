#pragma once
// Flow4D or DeltaFlow in training mode on the CPU (docs/model.md §2-5, §8): the VFE, the network and the
// point head with UNFOLDED parameters (each conv's raw weight and bias, each BatchNorm's gamma, beta and
// running statistics), a forward with batch statistics (or the running ones, eval mode), its backward to
// every learnable tensor of the official checkpoint, PyTorch's running-statistics update, and export back to
// the checkpoint layout.
//
// The network is not described a second time: the step order, the slots, which kernel map each step reads,
// its inputs and its activation all come from model::build_graph (the ONE graph description), and each
// step's raw weight from the checkpoint tensor `step.name + ".weight"` (its bias from `step.name + ".bias"`
// where model::model_tensor_shapes has one), its BatchNorm from `step.bn`. A fixed step (ConvStep::fixed:
// DeltaFlow's delta and its broadcast back to the frames) keeps the weights the model gives it and is no
// parameter. Kernel maps and the VFE's point features are data (SampleGeometry), built with the CPU
// reference and never differentiated.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "host_ref/kernel_map.h"
#include "host_ref/voxelize.h"
#include "train/batch_norm.h"
#include "train/point_layers.h"
#include "model/graph.h"
#include "model/window_input.h"

namespace flow4d::train {

// A checkpoint tensor in any scalar: the official shape, row-major (core::RawTensor's layout).
template <class T>
struct ParamTensor {
  std::vector<int64_t> shape;
  std::vector<T> data;
};
template <class T>
using ParamMap = std::map<std::string, ParamTensor<T>>;

// One graph step's parameters. w is (K * Cin) x Cout (core::ConvWeights' layout), Cin running over the step's
// inputs in concatenation order; bn is used only where has_bn (Flow4D's pooling and inverse convs have none),
// bias only where has_bias (DeltaFlow's residual shortcuts: added before the BatchNorm, as the conv's own).
template <class T>
struct ConvLayer {
  Rows<T> w;
  bool has_bn = false;
  BatchNorm<T> bn;
  bool has_bias = false;
  RowVec<T> bias;
  // The model's own weights (ConvStep::fixed), in w: used by forward and backward, never a parameter.
  bool fixed = false;
  std::vector<int64_t> shape;  // the checkpoint's shape of `name.weight` (model::model_tensor_shapes)
};

// Every parameter of the model, in the engine's layout. A gradient has the same type: w, gamma and beta
// hold dL/d(them), running statistics are left zero.
template <class T>
struct Flow4DParams {
  // The checkpoint modules of the VFE's layers and of the head, which each model names its own way
  // (model::model_tensor_shapes): "embedder_4D.feature_net.pfn_layers.0", "pointhead_3D.PPmodel_flow", ...
  std::string vfe_key, head_key;
  VfeParams<T> vfe;
  std::vector<ConvLayer<T>> convs;  // one per graph step, in step order
  HeadParams<T> head;
};

// What a window is before any weight touches it: voxels, VFE point features, levels and the kernel map of
// every step. Built once per sample; a forward may be repeated on it (finite differences, several epochs).
struct SampleGeometry {
  Voxelization voxels;
  RowMatrix features;                     // the 9 VFE features of every point, all frames (zeros if dropped)
  std::vector<uint32_t> level_sites;      // sites per level
  std::vector<KernelMap> maps;            // distinct maps
  std::vector<int> step_map;              // per graph step: its index in maps, -1 for the identity (1x1x1x1)
  uint32_t pc0_first = 0, pc0_count = 0;  // pc0's points among all voxelized points
  std::vector<int32_t> pc0_site;          // per pc0 model point: its level-0 site or -1 (dropped)
  std::vector<int32_t> head_rows;         // the pc0 model points with a site, ascending: the head's batch
  std::vector<int32_t> head_points;       // the same points as indices among all points
  std::vector<int32_t> head_sites;        // their sites
};
SampleGeometry prepare_sample(const model::ModelGraph& graph, const model::ModelInput& input);

enum class Mode { Train, Eval };

// What a forward leaves for backward() and update_running_stats().
template <class T>
struct Flow4DCache {
  Mode mode = Mode::Train;
  SampleGeometry geometry;
  VfeCache<T> vfe;                    // training mode only
  Rows<T> point_feats;                // VFE output per point (all frames)
  std::vector<Rows<T>> slots;         // every graph slot, post-activation
  std::vector<BatchNormCache<T>> bn;  // per step (training mode, steps with a BatchNorm)
  HeadCache<T> head;                  // training mode only
};

template <class T>
class TrainableFlow4D {
 public:
  // `weights` must hold exactly the official tensors (model::model_tensor_shapes(config)); the graph builder
  // checks them. BatchNorm eps: 1e-3 for the VFE, 1e-5 for the network and the head.
  TrainableFlow4D(const model::ModelConfig& config, const core::TensorMap& weights);

  // The graph's structure (steps, slots, levels). Its folded weights are dropped (they would go stale), but
  // for the fixed steps', which the model defines.
  const model::ModelGraph& graph() const { return graph_; }
  const Flow4DParams<T>& params() const { return params_; }
  Flow4DParams<T>& params() { return params_; }

  // The residual flow of pc0's model points (ModelInput::pc0_kept order), N0 x 3, zero rows for points
  // without a site, as ModelOutput::residual. Train: BatchNorm with the batch's statistics (the sites of a
  // level, or the points; the head's batch is pc0's points that have a site); Eval: running statistics.
  Rows<T> forward(const model::ModelInput& input, Flow4DCache<T>& cache, Mode mode = Mode::Train) const;
  Rows<T> forward(SampleGeometry geometry, Flow4DCache<T>& cache, Mode mode = Mode::Train) const;

  // dL/d(every parameter) from a training-mode cache and dL/d residual (N0 x 3; rows of dropped points are
  // ignored). Slots read by several steps sum their gradients.
  Flow4DParams<T> gradients(const Flow4DCache<T>& cache, const Rows<T>& d_residual) const;
  // The same keyed by checkpoint key, in the checkpoint's layout and shape; running statistics get none.
  ParamMap<T> backward(const Flow4DCache<T>& cache, const Rows<T>& d_residual) const;

  // PyTorch's running-statistics update (momentum 0.1) of every BatchNorm, from a training forward.
  void update_running_stats(const Flow4DCache<T>& cache);

  // Every tensor (running statistics included) in the official layout and shapes; model::build_graph loads
  // it, and export_weights() of a model loaded from W is W bit for bit.
  core::TensorMap export_weights() const;
  // The learnable tensors only, in the checkpoint layout and T; set_parameters writes the tensors it is
  // given back (keys must be learnable checkpoint keys, shapes must match).
  ParamMap<T> parameters() const;
  void set_parameters(const ParamMap<T>& values);
  // One value of a checkpoint tensor, by key and flat index in the checkpoint layout (running statistics
  // included): the live parameter, for perturbing it.
  T& parameter(const std::string& key, size_t index);

 private:
  model::ModelGraph graph_;
  Flow4DParams<T> params_;
};

// The learnable tensors of `p` (a model's parameters or a gradient of them) keyed by checkpoint key, in the
// checkpoint layout; `graph` gives the step names.
template <class T>
ParamMap<T> to_checkpoint(const model::ModelGraph& graph, const Flow4DParams<T>& p);

}  // namespace flow4d::train
