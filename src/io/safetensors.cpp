#include "io/safetensors.h"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "flow4d/error.h"
#include "core/half.h"
#include "io/output_path.h"

namespace flow4d::io {

using nlohmann::json;

SafetensorsFile read_safetensors(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))  // an ifstream opens one, and its size reads as 2^63 - 1
    throw Error("weights '" + path + "' is a directory, not a weights file (.safetensors)");
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error("cannot open weights file '" + path + "'");
  f.seekg(0, std::ios::end);
  const uint64_t file_size = uint64_t(f.tellg());
  f.seekg(0);
  auto bad = [&](const std::string& why) {
    return Error("weights file '" + path + "' is not valid safetensors: " + why);
  };
  if (file_size < 8) throw bad("shorter than its 8-byte header length");
  uint8_t len_bytes[8];
  f.read(reinterpret_cast<char*>(len_bytes), 8);
  uint64_t header_len = 0;
  for (int i = 7; i >= 0; --i) header_len = (header_len << 8) | len_bytes[i];
  if (header_len == 0 || header_len > (100u << 20) || header_len > file_size - 8)
    throw bad("header length " + std::to_string(header_len) + " does not fit the file (" + std::to_string(file_size) +
              " bytes)");
  std::string header(header_len, '\0');
  f.read(header.data(), std::streamsize(header_len));
  json h;
  try {
    h = json::parse(header);
  } catch (const json::exception& e) {
    throw bad(std::string("header is not JSON (") + e.what() + ")");
  }
  if (!h.is_object()) throw bad("header is not a JSON object");
  const uint64_t data_start = 8 + header_len, data_size = file_size - data_start;
  SafetensorsFile out;
  for (auto it = h.begin(); it != h.end(); ++it) {
    if (it.key() == "__metadata__") {
      if (!it->is_object()) throw bad("__metadata__ is not an object");
      for (auto m = it->begin(); m != it->end(); ++m) {
        if (!m->is_string()) throw bad("metadata value '" + m.key() + "' is not a string");
        out.metadata[m.key()] = m->get<std::string>();
      }
      continue;
    }
    const json& t = *it;
    if (!t.is_object() || !t.contains("dtype") || !t.contains("shape") || !t.contains("data_offsets") ||
        !t["dtype"].is_string() || !t["shape"].is_array() || !t["data_offsets"].is_array() ||
        t["data_offsets"].size() != 2)
      throw bad("entry '" + it.key() + "' lacks dtype, shape or data_offsets");
    core::RawTensor r;
    uint64_t count = 1;
    for (const json& d : t["shape"]) {
      if (!d.is_number_unsigned()) throw bad("entry '" + it.key() + "' has a non-integer dimension");
      if (d.get<uint64_t>() > (1ull << 34)) throw bad("entry '" + it.key() + "' is implausibly large");
      r.shape.push_back(d.get<int64_t>());
      count *= d.get<uint64_t>();
      if (count > (1ull << 34)) throw bad("entry '" + it.key() + "' is implausibly large");
    }
    if (!t["data_offsets"][0].is_number_unsigned() || !t["data_offsets"][1].is_number_unsigned())
      throw bad("entry '" + it.key() + "' has data_offsets that are not two non-negative integers");
    const uint64_t begin = t["data_offsets"][0].get<uint64_t>(), end = t["data_offsets"][1].get<uint64_t>();
    if (begin > end || end > data_size)
      throw bad("entry '" + it.key() + "' points past the end of the file (truncated?)");
    const std::string dtype = t["dtype"].get<std::string>();
    if (dtype != "F32" && dtype != "F16") {
      out.skipped[it.key()] = dtype;
      continue;
    }
    const uint64_t width = dtype == "F32" ? 4 : 2;
    if (end - begin != count * width)
      throw bad("entry '" + it.key() + "' has " + std::to_string(end - begin) + " bytes for " + std::to_string(count) +
                " " + dtype + " values");
    r.data.resize(count);
    f.seekg(std::streamoff(data_start + begin));
    if (width == 4) {
      f.read(reinterpret_cast<char*>(r.data.data()), std::streamsize(count * 4));
    } else {  // float16 storage is widened on load; every half is exactly a float
      std::vector<uint16_t> halves(count);
      f.read(reinterpret_cast<char*>(halves.data()), std::streamsize(count * 2));
      for (uint64_t i = 0; i < count; ++i) r.data[i] = core::half_to_float(halves[i]);
    }
    if (!f) throw bad("could not read entry '" + it.key() + "'");
    out.tensors.emplace(it.key(), std::move(r));
  }
  return out;
}

void write_safetensors(const std::string& path, const core::TensorMap& tensors,
                       const std::map<std::string, std::string>& metadata, bool overwrite, bool half) {
  if (!overwrite && std::filesystem::exists(std::filesystem::symlink_status(path)))
    throw Error("'" + path + "' exists; not replacing it");
  json h;
  h["__metadata__"] = metadata;
  uint64_t offset = 0;
  const uint64_t width = half ? 2 : 4;
  for (const auto& [name, t] : tensors) {
    h[name] = {{"dtype", half ? "F16" : "F32"},
               {"shape", t.shape},
               {"data_offsets", {offset, offset + t.data.size() * width}}};
    offset += t.data.size() * width;
  }
  std::string header = h.dump();
  while ((header.size() + 8) % 8) header += ' ';  // keep the data 8-byte aligned, as the format suggests
  std::string bytes(8, '\0');
  for (int i = 0; i < 8; ++i) bytes[i] = char(uint8_t(uint64_t(header.size()) >> (8 * i)));
  bytes += header;
  for (const auto& [name, t] : tensors) {
    if (!half) {
      bytes.append(reinterpret_cast<const char*>(t.data.data()), t.data.size() * 4);
      continue;
    }
    for (float v : t.data) {
      const uint16_t b = core::half_bits(v);
      bytes.append(reinterpret_cast<const char*>(&b), 2);
    }
  }
  write_file_atomically(path, bytes, existing_for(overwrite));
}

}  // namespace flow4d::io
