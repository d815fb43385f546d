// PLY: a text header of elements and their properties, then the elements in order, as text lines or
// packed little-endian values. The points are the `vertex` element's x, y and z.
#include <algorithm>
#include <array>
#include <cstring>
#include <sstream>

#include "flow4d/error.h"
#include "formats/point_cloud.h"

namespace flow4d::io {

namespace {

struct PlyProperty {
  std::string name;
  char kind = 'f';  // f float, i signed, u unsigned
  uint32_t size = 4;
  bool list = false;
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> props;
  size_t record() const {
    size_t r = 0;
    for (const auto& p : props) r += p.size;
    return r;
  }
};

bool scalar_type(const std::string& t, PlyProperty& p) {
  static const struct {
    const char* a;
    const char* b;
    char kind;
    uint32_t size;
  } kTypes[] = {{"char", "int8", 'i', 1},     {"uchar", "uint8", 'u', 1},   {"short", "int16", 'i', 2},
                {"ushort", "uint16", 'u', 2}, {"int", "int32", 'i', 4},     {"uint", "uint32", 'u', 4},
                {"float", "float32", 'f', 4}, {"double", "float64", 'f', 8}};
  for (const auto& k : kTypes)
    if (t == k.a || t == k.b) {
      p.kind = k.kind;
      p.size = k.size;
      return true;
    }
  return false;
}

struct PlyHeader {
  bool binary = false;
  std::vector<PlyElement> elements;
  size_t body = 0;
};

PlyHeader parse_header(const std::string& bytes, const std::string& path) {
  auto fail = [&](const std::string& why) { throw Error("'" + path + "': " + why); };
  if (bytes.compare(0, 3, "ply") != 0) fail("not a PLY file (no 'ply' magic)");
  PlyHeader h;
  size_t pos = 0;
  bool format = false;
  for (;;) {
    const size_t end = bytes.find('\n', pos);
    if (end == std::string::npos) fail("PLY header has no end_header line");
    std::istringstream line(bytes.substr(pos, end - pos));
    pos = end + 1;
    std::string key;
    line >> key;
    if (key == "end_header") break;
    if (key == "format") {
      std::string f;
      line >> f;
      if (f == "binary_big_endian") fail("big-endian PLY is not supported (convert it to binary_little_endian)");
      if (f != "ascii" && f != "binary_little_endian") fail("PLY format '" + f + "' is unknown");
      h.binary = f != "ascii";
      format = true;
    } else if (key == "element") {
      PlyElement e;
      std::string count;
      line >> e.name >> count;
      if (count.empty() || count.size() > 12 || count.find_first_not_of("0123456789") != std::string::npos)
        fail("PLY element '" + e.name + "' has count '" + count + "'");
      e.count = std::stoull(count);
      h.elements.push_back(e);
    } else if (key == "property") {
      if (h.elements.empty()) fail("PLY property before any element");
      PlyProperty p;
      std::string type;
      line >> type;
      if (type == "list") {
        p.list = true;
        std::string count_type, item_type;
        line >> count_type >> item_type;
      } else if (!scalar_type(type, p)) {
        fail("PLY property type '" + type + "' is unknown");
      }
      line >> p.name;
      h.elements.back().props.push_back(p);
    } else if (key != "comment" && key != "obj_info" && key != "ply" && !key.empty()) {
      fail("PLY header line '" + key + "' is unknown");
    }
  }
  if (!format) fail("PLY header has no format line");
  h.body = pos;
  return h;
}

double scalar(const char* p, const PlyProperty& q) {
  auto get = [p](auto v) {
    std::memcpy(&v, p, sizeof v);
    return double(v);
  };
  if (q.kind == 'f') return q.size == 4 ? get(float()) : get(double());
  if (q.kind == 'u') return q.size == 1 ? get(uint8_t()) : q.size == 2 ? get(uint16_t()) : get(uint32_t());
  return q.size == 1 ? get(int8_t()) : q.size == 2 ? get(int16_t()) : get(int32_t());
}

// Index of x, y, z and ground among the vertex properties; ground -1 when absent.
std::array<int, 4> vertex_columns(const PlyElement& v, const std::string& path) {
  std::array<int, 4> col = {-1, -1, -1, -1};
  for (size_t i = 0; i < v.props.size(); ++i) {
    const std::string& n = v.props[i].name;
    const int which = n == "x" ? 0 : n == "y" ? 1 : n == "z" ? 2 : n == "ground" ? 3 : -1;
    if (which < 0) continue;
    if (v.props[i].list) throw Error("'" + path + "': PLY vertex property '" + n + "' is a list");
    col[which] = int(i);
  }
  if (col[0] < 0 || col[1] < 0 || col[2] < 0) throw Error("'" + path + "': PLY vertex has no x, y and z properties");
  return col;
}

}  // namespace

PointCloud read_ply(const std::string& path) {
  const std::string bytes = read_file(path);
  const PlyHeader h = parse_header(bytes, path);
  size_t vertex = h.elements.size();
  for (size_t i = 0; i < h.elements.size() && vertex == h.elements.size(); ++i)
    if (h.elements[i].name == "vertex") vertex = i;
  if (vertex == h.elements.size()) throw Error("'" + path + "': PLY has no vertex element");
  const PlyElement& v = h.elements[vertex];
  const auto col = vertex_columns(v, path);
  for (const auto& p : v.props)
    if (p.list) throw Error("'" + path + "': PLY vertex has a list property '" + p.name + "'");
  PointCloud c;
  if (h.binary) {
    size_t offset = h.body;
    for (size_t i = 0; i < vertex; ++i)  // elements before the vertices must be skippable
      for (const auto& p : h.elements[i].props)
        if (p.list)
          throw Error("'" + path + "': PLY element '" + h.elements[i].name +
                      "' before the vertices has a list property");
    for (size_t i = 0; i < vertex; ++i) {
      const size_t rec = std::max<size_t>(h.elements[i].record(), 1);
      if (h.elements[i].count > (bytes.size() - std::min(offset, bytes.size())) / rec)
        throw Error("'" + path + "': PLY element '" + h.elements[i].name + "' declares more data than the file holds");
      offset += h.elements[i].count * h.elements[i].record();
    }
    const size_t rec = v.record();
    if (offset > bytes.size() || v.count > (bytes.size() - offset) / std::max<size_t>(rec, 1))
      throw Error("'" + path + "': PLY declares " + std::to_string(v.count) +
                  " vertices, more than the file holds (truncated?)");
    std::vector<size_t> at(v.props.size());
    for (size_t i = 1; i < at.size(); ++i) at[i] = at[i - 1] + v.props[i - 1].size;
    c.xyz.resize(3 * v.count);
    if (col[3] >= 0) c.ground.resize(v.count);
    for (size_t i = 0; i < v.count; ++i) {
      const char* r = bytes.data() + offset + i * rec;
      for (int a = 0; a < 3; ++a) c.xyz[3 * i + a] = float(scalar(r + at[col[a]], v.props[col[a]]));
      if (col[3] >= 0) c.ground[i] = scalar(r + at[col[3]], v.props[col[3]]) != 0;
    }
    return c;
  }
  std::istringstream in(bytes.substr(h.body));
  std::string line;
  for (size_t e = 0; e < vertex; ++e) {
    if (h.elements[e].count > bytes.size())
      throw Error("'" + path + "': PLY element '" + h.elements[e].name + "' declares more lines than the file holds");
    for (uint64_t i = 0; i < h.elements[e].count; ++i) std::getline(in, line);
  }
  if (v.count > bytes.size() / 6 + 1)
    throw Error("'" + path + "': PLY declares " + std::to_string(v.count) + " vertices, more than the file can hold");
  std::vector<double> vals(v.props.size());
  for (uint64_t i = 0; i < v.count; ++i) {
    if (!std::getline(in, line))
      throw Error("'" + path + "': PLY has " + std::to_string(i) + " vertex lines, declares " +
                  std::to_string(v.count));
    std::istringstream s(line);
    for (double& t : vals)
      if (!(s >> t))
        throw Error("'" + path + "': PLY vertex " + std::to_string(i) + " has fewer values than its properties");
    c.xyz.insert(c.xyz.end(), {float(vals[col[0]]), float(vals[col[1]]), float(vals[col[2]])});
    if (col[3] >= 0) c.ground.push_back(vals[col[3]] != 0);
  }
  return c;
}

void write_ply(const std::string& path, const PointCloud& c, bool binary) {
  const bool g = !c.ground.empty();
  std::ostringstream s;
  s << "ply\nformat " << (binary ? "binary_little_endian" : "ascii") << " 1.0\ncomment flow4d-vk\nelement vertex "
    << c.points() << "\nproperty float x\nproperty float y\nproperty float z\n"
    << (g ? "property uchar ground\n" : "") << "end_header\n";
  s.precision(9);
  for (size_t i = 0; i < c.points(); ++i) {
    if (binary) {
      s.write(reinterpret_cast<const char*>(&c.xyz[3 * i]), 12);
      if (g) s.put(char(c.ground[i]));
    } else {
      s << c.xyz[3 * i] << ' ' << c.xyz[3 * i + 1] << ' ' << c.xyz[3 * i + 2];
      if (g) s << ' ' << int(c.ground[i]);
      s << '\n';
    }
  }
  write_new_file(path, s.str());
}

}  // namespace flow4d::io
