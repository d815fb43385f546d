// DeltaFlow (OpenSceneFlow's src/models/deltaflow.py; docs/model.md §8) in the graph's vocabulary. Its
// 3D network is the engine's 4D one with a single time step, so every step is one of Flow4D's kinds:
//
//   level 0   the frames' voxels, (x, y, z, t) with t the frame: the VFE, exactly Flow4D's
//   level 1   their union over t, (x, y, z, 0): the delta is a pooling over t whose weights the model
//             defines, sum(c_k) I for pc1 and -c_k I for the frame k steps before pc0 (ref::time_delta)
//   2 .. 5    the MinkUNet's levels, x, y and z halved each time
//   level 0   the network's output broadcast back to every frame voxel of its (x, y, z) (the inverse of
//             the delta's pooling, W = I for every frame), where the point head gathers it as Flow4D's does
#include <algorithm>

#include "flow4d/error.h"
#include "host_ref/time_delta.h"
#include "model/graph_builder.h"

namespace flow4d::model {

namespace {

using Map = ConvStep::Map;
const KernelShape kSubm3{{3, 3, 3, 1}}, kDown{{2, 2, 2, 1}};

void check_options(const ModelConfig& c) {
  const DeltaFlowOptions& o = c.deltaflow;
  if (o.planes.size() != 10)
    throw Error("DeltaFlow: planes must have 10 entries, the model has " + std::to_string(o.planes.size()));
  if (o.num_layer.size() != 9)
    throw Error("DeltaFlow: num_layer must have 9 entries, the model has " + std::to_string(o.num_layer.size()));
  // The VFE and the point head are Flow4D's: 16 point features in, 16 voxel features out.
  if (o.planes.front() != 16 || o.planes.back() != 16)
    throw Error("DeltaFlow: planes must start and end with 16 (the engine's VFE and point head), the model has " +
                std::to_string(o.planes.front()) + " and " + std::to_string(o.planes.back()));
  for (uint32_t p : o.planes)
    if (p == 0 || p > 1024) throw Error("DeltaFlow: a plane width of " + std::to_string(p) + " (1 to 1024)");
  for (size_t i = 0; i + 1 < o.num_layer.size(); ++i)  // the ninth entry is never read
    if (o.num_layer[i] == 0 || o.num_layer[i] > 16)
      throw Error("DeltaFlow: num_layer[" + std::to_string(i) + "] = " + std::to_string(o.num_layer[i]) + " (1 to 16)");
  if (o.decoder != "default")
    throw Error("DeltaFlow: decoder_option '" + o.decoder + "' is not implemented (the engine runs 'default')");
  if (!(o.decay_factor >= 0 && o.decay_factor <= 16))
    throw Error("DeltaFlow: decay_factor " + std::to_string(o.decay_factor) + " (0 to 16)");
}

struct MinkBuilder {
  GraphBuilder& b;

  int conv(const std::string& name, Map map, const KernelShape& k, int level, std::vector<int> in, uint32_t cout,
           const std::string& bn, Activation act = Activation::ReLU, int residual = -1, bool bias = false) {
    return b.conv({"backbone." + name, map, k, level, std::move(in), cout, bn.empty() ? "" : "backbone." + bn,
                   "backbone." + name, act, residual, bias});
  }

  // ReLU(BN(SubM3(ReLU(BN(SubM3(x))))) + shortcut): the shortcut is x when it is one slot of the output's
  // width, else a 1x1 conv with a bias and a BatchNorm (no activation).
  int residual_block(const std::string& p, int level, const std::vector<int>& x, uint32_t out) {
    const int h = conv(p + ".net.0", Map::Submanifold, kSubm3, level, x, out, p + ".net.1");
    const bool identity = x.size() == 1 && b.channels(x) == out;
    const int shortcut = identity ? x[0]
                                  : conv(p + ".downsample.0", Map::Identity, {}, level, x, out, p + ".downsample.1",
                                         Activation::None, -1, true);
    return conv(p + ".net.3", Map::Submanifold, kSubm3, level, {h}, out, p + ".net.4", Activation::ReLU, shortcut);
  }
};

// The MinkUNet on level 1 (the union) up to level 5; returns its output slot, on level 1.
int add_minkunet(GraphBuilder& b, int input) {
  const DeltaFlowOptions& o = b.config().deltaflow;
  const std::vector<uint32_t>& P = o.planes;
  MinkBuilder m{b};
  // conv_input: two submanifold 3x3x3 convs on the union.
  int x = m.conv("conv_input.0", Map::Submanifold, kSubm3, 1, {input}, P[1], "conv_input.1");
  x = m.conv("conv_input.3", Map::Submanifold, kSubm3, 1, {x}, P[1], "conv_input.4");
  std::vector<int> skips = {x};
  for (int s = 1; s <= 4; ++s) {  // stage s: down to level s + 1, then num_layer[s - 1] residual blocks
    const std::string p = "stage" + std::to_string(s);
    x = m.conv(p + ".0.net.0", Map::Pool, kDown, s + 1, {x}, b.channels({x}), p + ".0.net.1");
    for (uint32_t j = 1; j <= o.num_layer[size_t(s - 1)]; ++j)
      x = m.residual_block(p + "." + std::to_string(j), s + 1, {x}, P[size_t(s + 1)]);
    if (s < 4) skips.push_back(x);
  }
  for (int u = 1; u <= 4; ++u) {  // up u: back to level 6 - u, joined with that level's skip
    const std::string p = "up" + std::to_string(u);
    const int level = 5 - u;
    const uint32_t width = P[size_t(u + 5)];
    const int up = m.conv(p + ".0.net.0", Map::Inverse, kDown, level, {x}, width, p + ".0.net.1");
    std::vector<int> in = {up, skips[size_t(level - 1)]};
    for (uint32_t j = 0; j < o.num_layer[size_t(u + 3)]; ++j) {
      x = m.residual_block(p + ".1." + std::to_string(j), level, in, width);
      in = {x};
    }
  }
  return x;
}

// W[t] = coefficient(t) * I for a pooling over the T frames (K = T offsets, offset t = frame t).
ConvWeights frame_diagonal(uint32_t frames, uint32_t channels, const std::vector<float>& per_frame) {
  ConvWeights w(frames, channels, channels);
  for (uint32_t t = 0; t < frames; ++t)
    for (uint32_t c = 0; c < channels; ++c) w.w(t * channels + c, c) = per_frame[t];
  return w;
}

}  // namespace

void walk_deltaflow(GraphBuilder& b) {
  ModelGraph& g = b.graph();
  check_options(g.config);
  const uint32_t T = g.config.num_frames(), C = g.config.deltaflow.planes.front();
  const KernelShape over_frames{{1, 1, 1, int32_t(T)}};
  g.level_strides = {over_frames, kDown, kDown, kDown, kDown};
  add_vfe(b, "pc2voxel.feature_net");
  g.input_slot = b.slot("frame voxel features", C, 0);

  // D = sum_k c_k (f_pc1 - f_k): pc1 (t = T - 1) weighs sum(c_k), the frame k before pc0 (t = T - 2 - k) -c_k.
  const std::vector<float> c = ref::delta_coefficients(T, g.config.deltaflow.decay_factor);
  std::vector<float> per_frame(T, 0.0f);
  for (uint32_t k = 0; k + 1 < T; ++k) per_frame[T - 1] += c[k], per_frame[T - 2 - k] = -c[k];
  const int delta = b.fixed_conv({"delta", Map::Pool, over_frames, 1, {g.input_slot}, C, "", "delta", Activation::None},
                                 frame_diagonal(T, C, per_frame));

  const int features = add_minkunet(b, delta);
  g.output_slot = b.fixed_conv(
      {"to frame voxels", Map::Inverse, over_frames, 0, {features}, C, "", "voxel features", Activation::None},
      frame_diagonal(T, C, std::vector<float>(T, 1.0f)));
  add_head(b, "flowdecoder");
}

}  // namespace flow4d::model
