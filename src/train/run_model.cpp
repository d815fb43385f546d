#include "train/run_model.h"

#include <cstdio>

#include "flow4d/error.h"
#include "io/safetensors.h"
#include "model/weights.h"

namespace flow4d::train {

namespace {

std::string list(const std::vector<uint32_t>& v) {
  std::string s;
  for (uint32_t n : v) s += (s.empty() ? "" : ",") + std::to_string(n);
  return "[" + s + "]";
}

// --voxel-size: another voxel edge over the same range. No weight's shape changes with it, so weights
// trained on one grid can seed a run on another; they then see every body at another scale, which is said.
void apply_voxel_size(TrainRun& o) {
  if (o.voxel_size == 0) return;
  if (!o.init.empty() && float(o.voxel_size) != o.config.voxels.voxel)
    std::fprintf(stderr, "flow4d train: --init '%s' was trained on %g m voxels; training it on %g m voxels\n",
                 o.init.c_str(), double(o.config.voxels.voxel), o.voxel_size);
  o.config.voxels.voxel = float(o.voxel_size);
  try {
    o.config.voxels.grid();
  } catch (const Error& e) {
    char size[32];
    std::snprintf(size, sizeof size, "%g", o.voxel_size);
    throw Error(std::string("train: --voxel-size ") + size + ": " + e.what());
  }
}

// `why` names the Flow4D model the run trains; DeltaFlow's options would be ignored without a word.
void refuse_deltaflow_options(const TrainRun& o, const std::string& why) {
  if (!o.planes.empty() || !o.num_layer.empty())
    throw Error("train: --planes and --num-layer are DeltaFlow's options; " + why);
}

// A fresh run: the model the options name, with its defaults where they name none.
void fresh_model(TrainRun& o) {
  o.config.model = o.model.empty() ? model::kFlow4D : o.model;
  if (!o.config.is_deltaflow()) {
    refuse_deltaflow_options(o, "the run trains Flow4D (--model deltaflow trains DeltaFlow)");
    o.config.block = o.block.empty() ? "STDB-P" : o.block;
    return;
  }
  if (!o.block.empty())
    throw Error("train: --block " + o.block + " is a Flow4D block type; DeltaFlow's residual blocks are --num-layer");
  if (!o.planes.empty()) o.config.deltaflow.planes = o.planes;
  if (!o.num_layer.empty()) o.config.deltaflow.num_layer = o.num_layer;
  try {
    model::model_tensor_shapes(o.config);  // the options' checks, before any work
  } catch (const Error& e) {
    throw Error(std::string("train: ") + e.what());
  }
}

// A run from weights: their model, which the options may name again but not contradict.
void model_of_init(TrainRun& o, const model::ModelConfig& c) {
  const std::string init = "--init '" + o.init + "' is a " + model::model_description(c);
  if (!o.model.empty() && o.model != c.model) throw Error("train: " + init + ", --model asks for " + o.model);
  o.config.model = c.model;
  if (!c.is_deltaflow()) {
    refuse_deltaflow_options(o, init);
    if (!o.block.empty() && o.block != c.block)
      throw Error("train: --init '" + o.init + "' is a " + c.block + " model, --block asks for " + o.block);
    o.config.block = c.block;
    return;
  }
  if (!o.block.empty()) throw Error("train: " + init + "; --block is a Flow4D option");
  if (!o.planes.empty() && o.planes != c.deltaflow.planes)
    throw Error("train: " + init + " with planes " + list(c.deltaflow.planes) + ", --planes asks for " +
                list(o.planes));
  if (!o.num_layer.empty() && o.num_layer != c.deltaflow.num_layer)
    throw Error("train: " + init + ", --num-layer asks for " + list(o.num_layer));
  o.config.deltaflow = c.deltaflow;
}

}  // namespace

void check_model_name(const std::string& name) {
  if (name.empty()) return;
  for (const std::string& m : model::model_names())
    if (m == name) return;
  throw Error("train: model must be flow4d or deltaflow, not '" + name + "'");
}

core::TensorMap initial_weights(TrainRun& o) {
  if (o.init.empty()) {
    fresh_model(o);
    apply_voxel_size(o);
    // Flow4D's draw as it always was, so a seed gives the weights it gave before DeltaFlow trained.
    return o.config.is_deltaflow() ? model::random_weights(o.seed, o.config)
                                   : model::random_flow4d_weights(o.seed, o.config.block);
  }
  const io::SafetensorsFile f = io::read_safetensors(o.init);
  const model::ModelConfig c = model::config_from_metadata(f.metadata, o.init);
  if (const std::string bad = model::implausible_value(f.tensors); !bad.empty())
    throw Error("train: --init '" + o.init + "': " + bad + ", which the weights loader refuses");
  // No weight's shape involves the time axis's length (nor does DeltaFlow's delta, which the model defines
  // for each frame count), so a model trained on fewer frames seeds a run on more: Flow4D's time taps
  // already see a neighbouring frame, they now see history too.
  if (c.num_frames() != o.config.num_frames())
    std::fprintf(stderr, "flow4d train: --init '%s' is a %u-frame model; training it as a %u-frame model\n",
                 o.init.c_str(), c.num_frames(), o.config.num_frames());
  model_of_init(o, c);
  // Nor does any shape involve the grid, so weights of another voxel size or range would load into the
  // default grid without complaint and be trained to read geometry at a scale they were not made for:
  // the run keeps the grid the weights were trained on.
  const uint32_t frames = o.config.voxels.frames;
  o.config.voxels = c.voxels;
  o.config.voxels.frames = frames;
  apply_voxel_size(o);
  return f.tensors;
}

void describe_model(const model::ModelConfig& c, std::map<std::string, std::string>& d) {
  if (c.is_deltaflow())
    d["model"] = c.model;
  else
    d["block"] = c.block;
}

bool same_model(const model::ModelConfig& a, const model::ModelConfig& b) {
  if (a.model != b.model) return false;
  if (!a.is_deltaflow()) return a.block == b.block;
  const model::DeltaFlowOptions &x = a.deltaflow, &y = b.deltaflow;
  return x.planes == y.planes && x.num_layer == y.num_layer && x.decay_factor == y.decay_factor &&
         x.decoder == y.decoder;
}

}  // namespace flow4d::train
