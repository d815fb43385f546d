// PCL's PCD format: a text header (FIELDS, SIZE, TYPE, COUNT, WIDTH, HEIGHT, POINTS, DATA), then the
// points as text lines, packed records, or LZF-compressed field-major arrays. A row whose x, y and z are all
// NaN (how PCL writes the invalid points of a non-dense cloud) is dropped; any other non-finite coordinate
// is refused, naming the row.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <map>
#include <sstream>

#include "flow4d/error.h"
#include "formats/lzf.h"
#include "formats/point_cloud.h"

namespace flow4d::io {

namespace {

struct PcdField {
  std::string name;
  char type = 'F';    // I, U or F
  uint32_t size = 4;  // bytes per value
  uint32_t count = 1;
  size_t offset = 0;  // in a packed record
};

struct PcdHeader {
  std::vector<PcdField> fields;
  size_t points = 0, record = 0;  // record: bytes per point
  std::string data;
  size_t body = 0;  // where the data starts in the file
  int x = -1, y = -1, z = -1, ground = -1;
};

std::vector<std::string> words(const std::string& line) {
  std::istringstream s(line);
  std::vector<std::string> w;
  for (std::string t; s >> t;) w.push_back(t);
  return w;
}

uint64_t number(const std::string& s, const std::string& what, const std::string& path) {
  if (s.empty() || s.size() > 12 || s.find_first_not_of("0123456789") != std::string::npos)
    throw Error("'" + path + "': PCD header " + what + " '" + s + "' is not a count");
  return std::stoull(s);
}

void describe_fields(PcdHeader& h, const std::map<std::string, std::vector<std::string>>& keys,
                     const std::string& path) {
  auto need = [&](const char* k) -> const std::vector<std::string>& {
    auto it = keys.find(k);
    if (it == keys.end()) throw Error("'" + path + "': PCD header has no " + k + " line");
    return it->second;
  };
  const auto &names = need("FIELDS"), &sizes = need("SIZE"), &types = need("TYPE");
  const std::vector<std::string> counts =
      keys.count("COUNT") ? keys.at("COUNT") : std::vector<std::string>(names.size(), "1");
  if (sizes.size() != names.size() || types.size() != names.size() || counts.size() != names.size())
    throw Error("'" + path + "': PCD header FIELDS, SIZE, TYPE and COUNT list different numbers of fields");
  for (size_t i = 0; i < names.size(); ++i) {
    PcdField f{names[i], types[i].size() == 1 ? types[i][0] : '?', uint32_t(number(sizes[i], "SIZE", path)),
               uint32_t(number(counts[i], "COUNT", path)), h.record};
    const bool ok = (f.type == 'F' && (f.size == 4 || f.size == 8)) ||
                    ((f.type == 'I' || f.type == 'U') && (f.size == 1 || f.size == 2 || f.size == 4 || f.size == 8));
    if (!ok || f.count == 0 || f.count > 4096)
      throw Error("'" + path + "': PCD field '" + f.name + "' has an unsupported type " + types[i] + sizes[i] + " x " +
                  counts[i]);
    h.record += size_t(f.size) * f.count;
    int* slot = f.name == "x"        ? &h.x
                : f.name == "y"      ? &h.y
                : f.name == "z"      ? &h.z
                : f.name == "ground" ? &h.ground
                                     : nullptr;
    if (slot) *slot = int(h.fields.size());
    h.fields.push_back(f);
  }
  for (int a : {h.x, h.y, h.z})
    if (a < 0 || h.fields[a].type != 'F' || h.fields[a].count != 1)
      throw Error("'" + path + "': PCD needs float fields x, y and z (FIELDS " + [&] {
        std::string s;
        for (const auto& n : names) s += (s.empty() ? "" : " ") + n;
        return s;
      }() + ")");
  if (h.ground >= 0 && (h.fields[h.ground].type == 'F' || h.fields[h.ground].count != 1))
    throw Error("'" + path + "': PCD field 'ground' must be one integer per point");
}

PcdHeader parse_header(const std::string& bytes, const std::string& path) {
  PcdHeader h;
  std::map<std::string, std::vector<std::string>> keys;
  size_t pos = 0;
  while (h.data.empty()) {
    const size_t end = bytes.find('\n', pos);
    if (end == std::string::npos) throw Error("'" + path + "': PCD header has no DATA line");
    std::vector<std::string> w = words(bytes.substr(pos, end - pos));
    pos = end + 1;
    if (w.empty() || w[0][0] == '#') continue;
    const std::string key = w[0];
    w.erase(w.begin());
    if (key == "DATA")
      h.data = w.empty() ? "?" : w[0];
    else
      keys[key] = w;
  }
  h.body = pos;
  describe_fields(h, keys, path);
  const uint64_t width = keys.count("WIDTH") && !keys["WIDTH"].empty() ? number(keys["WIDTH"][0], "WIDTH", path) : 0;
  const uint64_t height =
      keys.count("HEIGHT") && !keys["HEIGHT"].empty() ? number(keys["HEIGHT"][0], "HEIGHT", path) : 1;
  if (width && height > (uint64_t(1) << 40) / width)
    throw Error("'" + path + "': PCD WIDTH x HEIGHT is implausibly large");
  h.points =
      keys.count("POINTS") && !keys["POINTS"].empty() ? number(keys["POINTS"][0], "POINTS", path) : width * height;
  if (h.data != "ascii" && h.data != "binary" && h.data != "binary_compressed")
    throw Error("'" + path + "': PCD DATA '" + h.data + "' is not ascii, binary or binary_compressed");
  return h;
}

double value_at(const char* p, const PcdField& f) {
  auto get = [p](auto v) {
    std::memcpy(&v, p, sizeof v);
    return double(v);
  };
  if (f.type == 'F') return f.size == 4 ? get(float()) : get(double());
  if (f.type == 'U')
    return f.size == 1   ? get(uint8_t())
           : f.size == 2 ? get(uint16_t())
           : f.size == 4 ? get(uint32_t())
                         : get(uint64_t());
  return f.size == 1 ? get(int8_t()) : f.size == 2 ? get(int16_t()) : f.size == 4 ? get(int32_t()) : get(int64_t());
}

// PCL writes an invalid point of a non-dense cloud as x, y and z all NaN: such a row is no point and is
// dropped (with its other fields, so a ground field stays aligned). A row with only some coordinates NaN,
// or an infinite one, is damage rather than that convention, and is refused. Returns whether to keep it.
// "point 3", with its line in the file for ascii data (line 0: binary, no lines).
std::string row_name(size_t i, size_t line) {
  return "point " + std::to_string(i) + (line ? " (line " + std::to_string(line) + ")" : "");
}

bool keep_point(double x, double y, double z, size_t i, size_t line, const std::string& path) {
  if (std::isnan(x) && std::isnan(y) && std::isnan(z)) return false;
  if (std::isfinite(x) && std::isfinite(y) && std::isfinite(z)) return true;
  std::ostringstream xyz;
  xyz << x << ' ' << y << ' ' << z;
  throw Error("'" + path + "': PCD " + row_name(i, line) + " has a non-finite coordinate (x y z = " + xyz.str() +
              "); only a row with x, y and z all NaN (PCL's invalid point) is read, as no point: fix or drop the row");
}

// Packed records (binary) or field-major arrays (binary_compressed, after decompression) into the cloud.
PointCloud from_arrays(const PcdHeader& h, const char* data, bool field_major, const std::string& path) {
  PointCloud c;
  c.xyz.reserve(3 * h.points);
  if (h.ground >= 0) c.ground.reserve(h.points);
  auto at = [&](int field, size_t i) {
    const PcdField& f = h.fields[field];
    return data + (field_major ? f.offset * h.points + i * f.size : i * h.record + f.offset);
  };
  for (size_t i = 0; i < h.points; ++i) {
    const double x = value_at(at(h.x, i), h.fields[h.x]), y = value_at(at(h.y, i), h.fields[h.y]),
                 z = value_at(at(h.z, i), h.fields[h.z]);
    if (!keep_point(x, y, z, i, 0, path)) continue;
    c.xyz.insert(c.xyz.end(), {float(x), float(y), float(z)});
    if (h.ground >= 0) c.ground.push_back(value_at(at(h.ground, i), h.fields[h.ground]) != 0);
  }
  return c;
}

// One value of an ascii row, as PCL writes it: a decimal number, "nan" or "inf" (std::from_chars reads all
// of them, and without the locale a stream would use).
bool parse_value(const std::string& token, double& v) {
  const char* first = token.data() + (token.size() > 1 && token[0] == '+');
  const char* last = token.data() + token.size();
  const auto [end, ec] = std::from_chars(first, last, v);
  return ec == std::errc() && end == last;
}

PointCloud from_ascii(const PcdHeader& h, const std::string& bytes, const std::string& path) {
  size_t tokens_per_point = 0, x = 0, y = 0, z = 0, g = 0;
  for (size_t f = 0; f < h.fields.size(); ++f) {
    const size_t first = tokens_per_point;
    if (int(f) == h.x) x = first;
    if (int(f) == h.y) y = first;
    if (int(f) == h.z) z = first;
    if (int(f) == h.ground) g = first;
    tokens_per_point += h.fields[f].count;
  }
  if (h.points > bytes.size() / (2 * tokens_per_point) + 1)
    throw Error("'" + path + "': PCD declares " + std::to_string(h.points) + " points, more than the file can hold");
  PointCloud c;
  c.xyz.reserve(3 * h.points);
  std::istringstream in(bytes.substr(h.body));
  std::string line;
  std::vector<double> v(tokens_per_point);
  const size_t first_line = size_t(std::count(bytes.begin(), bytes.begin() + ptrdiff_t(h.body), '\n')) + 1;
  for (size_t i = 0; i < h.points; ++i) {
    if (!std::getline(in, line))
      throw Error("'" + path + "': PCD has " + std::to_string(i) + " point lines, declares " +
                  std::to_string(h.points));
    std::istringstream s(line);
    const size_t line_number = first_line + i;
    std::string token;
    for (double& t : v) {
      if (!(s >> token))
        throw Error("'" + path + "': PCD " + row_name(i, line_number) + " has fewer values than its fields");
      if (!parse_value(token, t))
        throw Error("'" + path + "': PCD " + row_name(i, line_number) + ": '" + token + "' is not a number");
    }
    if (!keep_point(v[x], v[y], v[z], i, line_number, path)) continue;
    c.xyz.insert(c.xyz.end(), {float(v[x]), float(v[y]), float(v[z])});
    if (h.ground >= 0) c.ground.push_back(v[g] != 0);
  }
  return c;
}

}  // namespace

PointCloud read_pcd(const std::string& path) {
  const std::string bytes = read_file(path);
  const PcdHeader h = parse_header(bytes, path);
  if (h.data == "ascii") return from_ascii(h, bytes, path);
  const size_t available = bytes.size() - h.body;
  if (h.data == "binary") {
    if (h.record && h.points > available / h.record)
      throw Error("'" + path + "': PCD declares " + std::to_string(h.points) + " points of " +
                  std::to_string(h.record) + " bytes, the file holds " + std::to_string(available) +
                  " bytes of data (truncated?)");
    return from_arrays(h, bytes.data() + h.body, false, path);
  }
  uint32_t packed = 0, unpacked = 0;
  if (available < 8) throw Error("'" + path + "': PCD binary_compressed data is truncated");
  std::memcpy(&packed, bytes.data() + h.body, 4);
  std::memcpy(&unpacked, bytes.data() + h.body + 4, 4);
  if (packed > available - 8)
    throw Error("'" + path + "': PCD compressed size " + std::to_string(packed) + " exceeds the file");
  if (h.record == 0 || unpacked % h.record != 0 || h.points != unpacked / h.record)
    throw Error("'" + path + "': PCD declares " + std::to_string(h.points) + " points of " + std::to_string(h.record) +
                " bytes, its compressed data holds " + std::to_string(unpacked) + " bytes");
  if (uint64_t(unpacked) > uint64_t(packed) * 90 + 64)
    throw Error("'" + path + "': PCD uncompressed size is implausible for its compressed size");
  std::vector<uint8_t> raw;
  try {
    raw = lzf_decompress({reinterpret_cast<const uint8_t*>(bytes.data()) + h.body + 8, packed}, unpacked);
  } catch (const Error& e) {
    throw Error("'" + path + "': " + e.what());  // the decompressor does not know the file
  }
  return from_arrays(h, reinterpret_cast<const char*>(raw.data()), true, path);
}

void write_pcd(const std::string& path, const PointCloud& c, PcdData data) {
  const size_t n = c.points();
  const bool g = !c.ground.empty();
  std::ostringstream h;
  h << "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z intensity" << (g ? " ground" : "")
    << "\nSIZE 4 4 4 4" << (g ? " 1" : "") << "\nTYPE F F F F" << (g ? " U" : "") << "\nCOUNT 1 1 1 1"
    << (g ? " 1" : "") << "\nWIDTH " << n << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << n << "\nDATA "
    << (data == PcdData::Ascii    ? "ascii"
        : data == PcdData::Binary ? "binary"
                                  : "binary_compressed")
    << "\n";
  std::string out = h.str();
  const float zero = 0;
  if (data == PcdData::Ascii) {
    std::ostringstream s;
    s.precision(9);
    for (size_t i = 0; i < n; ++i)
      s << c.xyz[3 * i] << ' ' << c.xyz[3 * i + 1] << ' ' << c.xyz[3 * i + 2] << " 0"
        << (g ? " " + std::to_string(int(c.ground[i])) : "") << '\n';
    out += s.str();
  } else if (data == PcdData::Binary) {
    for (size_t i = 0; i < n; ++i) {
      out.append(reinterpret_cast<const char*>(&c.xyz[3 * i]), 12);
      out.append(reinterpret_cast<const char*>(&zero), 4);
      if (g) out.push_back(char(c.ground[i]));
    }
  } else {
    std::string soa;
    for (int a = 0; a < 3; ++a)
      for (size_t i = 0; i < n; ++i) soa.append(reinterpret_cast<const char*>(&c.xyz[3 * i + a]), 4);
    soa.append(4 * n, '\0');
    if (g) soa.append(c.ground.begin(), c.ground.end());
    const std::vector<uint8_t> packed = lzf_compress({reinterpret_cast<const uint8_t*>(soa.data()), soa.size()});
    const uint32_t sizes[2] = {uint32_t(packed.size()), uint32_t(soa.size())};
    out.append(reinterpret_cast<const char*>(sizes), 8);
    out.append(packed.begin(), packed.end());
  }
  write_new_file(path, out);
}

}  // namespace flow4d::io
