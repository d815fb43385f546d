#include "formats/npy.h"

namespace flow4d::io {

namespace {

std::string npy(const std::string& descr, const std::string& shape, const char* data, size_t bytes) {
  std::string header = "{'descr': '" + descr + "', 'fortran_order': False, 'shape': " + shape + ", }";
  const size_t unpadded = 10 + header.size() + 1;  // magic, version, length, header, newline
  header.append((64 - unpadded % 64) % 64, ' ');
  header.push_back('\n');
  std::string out = "\x93NUMPY";
  out.push_back('\x01');
  out.push_back('\x00');
  out.push_back(char(header.size() & 0xff));
  out.push_back(char(header.size() >> 8));
  out += header;
  out.append(data, bytes);
  return out;
}

}  // namespace

std::string npy_float32(const std::vector<float>& data, size_t rows, size_t cols) {
  return npy("<f4", "(" + std::to_string(rows) + ", " + std::to_string(cols) + ")",
             reinterpret_cast<const char*>(data.data()), data.size() * 4);
}

std::string npy_bool(const std::vector<uint8_t>& data) {
  std::string bytes(data.size(), '\0');
  for (size_t i = 0; i < data.size(); ++i) bytes[i] = data[i] ? 1 : 0;
  return npy("|b1", "(" + std::to_string(data.size()) + ",)", bytes.data(), bytes.size());
}

}  // namespace flow4d::io
