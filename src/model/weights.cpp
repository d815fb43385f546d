#include "model/weights.h"

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "flow4d/error.h"
#include "io/safetensors.h"

namespace flow4d::model {

using nlohmann::json;

namespace {

// A JSON list of whole numbers, as the converter writes planes and num_layer.
std::vector<uint32_t> whole_numbers(const std::string& text, const char* what) {
  const json v = json::parse(text);
  if (!v.is_array()) throw Error(std::string(what) + " must be a list of whole numbers, got " + text);
  std::vector<uint32_t> out;
  for (const json& n : v) {
    if (!n.is_number_integer() || n.get<int64_t>() < 0 || n.get<int64_t>() > 100000)
      throw Error(std::string(what) + " must be a list of whole numbers, got " + text);
    out.push_back(n.get<uint32_t>());
  }
  return out;
}

void read_deltaflow_options(const std::map<std::string, std::string>& m, const std::string& path, DeltaFlowOptions& o) {
  auto need = [&](const char* key) -> const std::string& {
    auto it = m.find(key);
    if (it == m.end())
      throw Error("weights file '" + path + "': a DeltaFlow model without '" + key + "' in its metadata");
    return it->second;
  };
  try {
    o.planes = whole_numbers(need("planes"), "planes");
    o.num_layer = whole_numbers(need("num_layer"), "num_layer");
    const json decay = json::parse(need("decay_factor"));
    if (!decay.is_number() || !std::isfinite(decay.get<double>()))
      throw Error("decay_factor must be a finite number, got " + need("decay_factor"));
    o.decay_factor = decay.get<double>();
    o.decoder = need("decoder_option");
  } catch (const json::exception& e) {
    throw Error("weights file '" + path + "': unreadable DeltaFlow metadata (" + e.what() + ")");
  }
}

}  // namespace

model::ModelConfig config_from_metadata(const std::map<std::string, std::string>& m, const std::string& path) {
  auto need = [&](const char* key) -> const std::string& {
    auto it = m.find(key);
    if (it == m.end())
      throw Error("weights file '" + path + "' has no '" + key +
                  "' in its metadata: convert the checkpoint with "
                  "tools/convert_checkpoint.py");
    return it->second;
  };
  if (need("format") != kFormat)
    throw Error("weights file '" + path + "' has format '" + need("format") + "', this build reads '" + kFormat + "'");
  model::ModelConfig c;
  try {
    const std::string& frames = need("num_frames");
    if (frames.empty() || frames.size() > 2 || frames.find_first_not_of("0123456789") != std::string::npos ||
        std::stoul(frames) < 2)
      throw Error("num_frames '" + frames + "' is not a whole number of frames from 2 to 99");
    c.voxels.frames = uint32_t(std::stoul(frames));
    const json voxel = json::parse(need("voxel_size"));
    const json range = json::parse(need("point_cloud_range"));
    auto number = [](const json& v, const char* what) {
      if (!v.is_number() || !std::isfinite(v.get<double>()))
        throw Error(std::string(what) + " must hold finite numbers, got " + v.dump());
      return v.get<float>();
    };
    if (!range.is_array() || range.size() != 6) throw Error("point_cloud_range must have 6 numbers");
    std::array<float, 3> vs{};
    if (voxel.is_array()) {
      if (voxel.size() != 3) throw Error("voxel_size must have 3 numbers");
      for (int a = 0; a < 3; ++a) vs[a] = number(voxel[a], "voxel_size");
    } else {
      vs.fill(number(voxel, "voxel_size"));
    }
    if (!(vs[0] > 0)) throw Error("voxel_size must be positive");
    for (int a = 0; a < 6; ++a) number(range[a], "point_cloud_range");
    if (vs[0] != vs[1] || vs[1] != vs[2]) throw Error("only cubic voxels are supported");
    c.voxels.voxel = vs[0];
    for (int a = 0; a < 3; ++a) c.voxels.min[a] = range[a].get<float>(), c.voxels.max[a] = range[3 + a].get<float>();
  } catch (const Error& e) {
    throw Error("weights file '" + path + "': model metadata: " + e.what());
  } catch (const json::exception& e) {
    throw Error("weights file '" + path + "': unreadable model metadata (" + e.what() + ")");
  } catch (const std::logic_error& e) {
    throw Error("weights file '" + path + "': unreadable model metadata (" + e.what() + ")");
  }
  if (m.count("block")) c.block = m.at("block");
  if (m.count("model")) c.model = m.at("model");
  if (c.is_deltaflow()) read_deltaflow_options(m, path, c.deltaflow);
  c.voxels.grid();  // throws a clear message on a degenerate range
  return c;
}

std::map<std::string, std::string> metadata_for(const model::ModelConfig& c, const std::string& source) {
  json range = {c.voxels.min[0], c.voxels.min[1], c.voxels.min[2], c.voxels.max[0], c.voxels.max[1], c.voxels.max[2]};
  json voxel = {c.voxels.voxel, c.voxels.voxel, c.voxels.voxel};
  std::map<std::string, std::string> m = {{"format", kFormat},          {"num_frames", std::to_string(c.num_frames())},
                                          {"voxel_size", voxel.dump()}, {"point_cloud_range", range.dump()},
                                          {"source", source},           {"model", c.model}};
  if (!c.is_deltaflow()) {
    m["block"] = c.block;
    return m;
  }
  m["planes"] = json(c.deltaflow.planes).dump();
  m["num_layer"] = json(c.deltaflow.num_layer).dump();
  m["decay_factor"] = json(c.deltaflow.decay_factor).dump();
  m["decoder_option"] = c.deltaflow.decoder;
  return m;
}

// The converter refuses these values; a file that did not come through it is held to the same rule here.
std::string implausible_value(const TensorMap& tensors) {
  for (const auto& [name, t] : tensors) {
    const bool variance = name.find("running_var") != std::string::npos;
    for (size_t i = 0; i < t.data.size(); ++i) {
      const float v = t.data[i];
      const char* why = !std::isfinite(v)    ? "is not finite"
                        : variance && v < 0  ? "is a negative variance"
                        : std::abs(v) > 1e6f ? "is implausibly large (above 1e6)"
                                             : nullptr;
      if (!why) continue;
      char value[32];  // %g: 2.3e+06 reads at a glance, where to_string's 2300000.000000 does not
      std::snprintf(value, sizeof value, "%g", double(v));
      return "tensor '" + name + "' value " + std::to_string(i) + " (" + value + ") " + why;
    }
  }
  return "";
}

model::ModelGraph load_graph(const std::string& path) {
  io::SafetensorsFile f = io::read_safetensors(path);
  const model::ModelConfig config = config_from_metadata(f.metadata, path);
  for (const auto& [name, dtype] : f.skipped)
    if (name.find("num_batches_tracked") == std::string::npos)
      throw Error("weights file '" + path + "': tensor '" + name + "' is " + dtype + ", expected F32");
  if (const std::string bad = implausible_value(f.tensors); !bad.empty())
    throw Error("weights file '" + path + "': " + bad);
  try {
    return model::build_flow4d_graph(config, f.tensors);
  } catch (const Error& e) {
    throw Error("weights file '" + path + "': " + e.what());
  }
}

model::ModelGraph untrained_graph(const model::ModelConfig& config, uint32_t seed) {
  return model::build_graph(config, model::random_weights(seed, config));
}

}  // namespace flow4d::model
