#include "train/checkpoint.h"

#include "flow4d/error.h"
#include "io/safetensors.h"
#include "model/weights.h"

namespace flow4d::train {

namespace {
constexpr const char *kWeight = "weights/", *kFirst = "adam_m/", *kSecond = "adam_v/";
constexpr const char* kFormat = "flow4d-train-checkpoint-1";

core::RawTensor as_tensor(const train::Rows<float>& r) {
  core::RawTensor t;
  t.shape = {int64_t(r.size())};
  t.data.assign(r.data(), r.data() + r.size());
  return t;
}
train::Rows<float> as_row(const core::RawTensor& t) {
  train::Rows<float> r(1, Eigen::Index(t.data.size()));
  std::copy(t.data.begin(), t.data.end(), r.data());
  return r;
}
bool starts(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }
}  // namespace

void save_checkpoint(const std::string& path, const Checkpoint& c) {
  core::TensorMap tensors;
  for (const auto& [key, t] : c.weights) tensors[kWeight + key] = t;
  for (const auto& [key, m] : c.adam.moments) {
    tensors[kFirst + key] = as_tensor(m.m);
    tensors[kSecond + key] = as_tensor(m.v);
  }
  std::map<std::string, std::string> meta = model::metadata_for(c.config, "flow4d train");
  for (const auto& [k, v] : c.run) meta["run." + k] = v;
  meta["checkpoint"] = kFormat;
  meta["step"] = std::to_string(c.step);
  meta["adam_step"] = std::to_string(c.adam.step);
  io::write_safetensors(path, tensors, meta, true);
}

Checkpoint load_checkpoint(const std::string& path) {
  const io::SafetensorsFile f = io::read_safetensors(path);
  auto meta = [&](const std::string& key) -> const std::string& {
    auto it = f.metadata.find(key);
    if (it == f.metadata.end()) throw Error("'" + path + "' is not a flow4d training checkpoint (no '" + key + "')");
    return it->second;
  };
  if (meta("checkpoint") != kFormat)
    throw Error("'" + path + "': unknown checkpoint format '" + meta("checkpoint") + "'");
  Checkpoint c;
  c.config = model::config_from_metadata(f.metadata, path);
  try {
    c.step = std::stoll(meta("step"));
    c.adam.step = std::stoll(meta("adam_step"));
  } catch (const std::logic_error&) {
    throw Error("'" + path + "': its step counts are not numbers");
  }
  for (const auto& [k, v] : f.metadata)
    if (starts(k, "run.")) c.run[k.substr(4)] = v;
  for (const auto& [key, t] : f.tensors) {
    if (starts(key, kWeight))
      c.weights[key.substr(std::string(kWeight).size())] = t;
    else if (starts(key, kFirst))
      c.adam.moments[key.substr(std::string(kFirst).size())].m = as_row(t);
    else if (starts(key, kSecond))
      c.adam.moments[key.substr(std::string(kSecond).size())].v = as_row(t);
    else
      throw Error("'" + path + "': unexpected tensor '" + key + "' in a training checkpoint");
  }
  for (const auto& [key, m] : c.adam.moments)
    if (m.m.size() == 0 || m.m.size() != m.v.size())
      throw Error("'" + path + "': Adam moments of '" + key + "' are incomplete");
  return c;
}

}  // namespace flow4d::train
