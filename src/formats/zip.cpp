#include "formats/zip.h"

#include <algorithm>
#include <array>
#include <fstream>
#include <iterator>

#include "flow4d/error.h"
#include "io/output_path.h"

namespace flow4d::io {

namespace {

constexpr uint64_t kZip32Limit = 0xffffffffull;

std::array<uint32_t, 256> crc_table() {
  std::array<uint32_t, 256> t{};
  for (uint32_t n = 0; n < 256; ++n) {
    uint32_t c = n;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xedb88320u ^ (c >> 1) : c >> 1;
    t[n] = c;
  }
  return t;
}

// Little-endian fields of the zip headers.
struct Bytes {
  std::string s;
  Bytes& u16(uint32_t v) {
    s.push_back(char(v & 0xff));
    s.push_back(char((v >> 8) & 0xff));
    return *this;
  }
  Bytes& u32(uint32_t v) { return u16(v & 0xffff).u16(v >> 16); }
  Bytes& str(const std::string& v) {
    s += v;
    return *this;
  }
};

struct Written {
  std::string name;
  uint32_t crc, size, offset;
};

// The header fields shared by the local header and the central directory: version 2.0, flags (bit 11: the
// name is UTF-8, set for names beyond ASCII so unzip tools decode them right), stored, time and date
// 1980-01-01 00:00 (reproducible archives), crc, sizes, name length.
Bytes& common_fields(Bytes& b, const Written& w) {
  const bool ascii = std::all_of(w.name.begin(), w.name.end(), [](char c) { return (unsigned char)c < 0x80; });
  return b.u16(20)
      .u16(ascii ? 0 : 0x0800)
      .u16(0)
      .u16(0)
      .u16(0x21)
      .u32(w.crc)
      .u32(w.size)
      .u32(w.size)
      .u16(uint32_t(w.name.size()));
}

// An entry name stays inside the folder it is extracted into: relative, '/'-separated, every part a plain
// name (no "." or "..", no backslash, no control character), UTF-8.
void check_entry_name(const std::string& name) {
  if (name.size() > 0xffff) throw Error("zip: an entry name of " + std::to_string(name.size()) + " bytes");
  size_t start = 0;
  for (size_t slash = name.find('/');; slash = name.find('/', start)) {
    check_path_component(name.substr(start, slash - start), "zip entry '" + name + "': the part");
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
}

std::string read_whole(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot read '" + path + "'");
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

uint32_t crc32(const void* data, size_t bytes, uint32_t crc) {
  static const std::array<uint32_t, 256> table = crc_table();
  const auto* p = static_cast<const unsigned char*>(data);
  crc = ~crc;
  for (size_t i = 0; i < bytes; ++i) crc = table[(crc ^ p[i]) & 0xff] ^ (crc >> 8);
  return ~crc;
}

uint64_t write_zip(const std::string& path, const std::vector<ZipEntry>& entries, Existing existing) {
  if (entries.size() >= 0xffff)
    throw Error("zip: " + std::to_string(entries.size()) + " entries need zip64, which is not written");
  AtomicFile out(path, existing);
  std::vector<Written> done;
  for (const ZipEntry& e : entries) check_entry_name(e.name);
  for (const ZipEntry& e : entries) {
    const std::string data = read_whole(e.source);
    if (data.size() >= kZip32Limit || out.written() + data.size() >= kZip32Limit)
      throw Error("zip: '" + path + "' would reach 4 GiB, which needs zip64 (not written); split the submission");
    const Written w{e.name, crc32(data.data(), data.size()), uint32_t(data.size()), uint32_t(out.written())};
    Bytes local;
    local.u32(0x04034b50);
    common_fields(local, w).u16(0).str(w.name);
    out.write(local.s.data(), local.s.size());
    out.write(data.data(), data.size());
    done.push_back(w);
  }
  const uint64_t directory = out.written();
  Bytes central;
  for (const Written& w : done) {
    central.u32(0x02014b50).u16(20);
    common_fields(central, w).u16(0).u16(0).u16(0).u16(0).u32(0).u32(w.offset).str(w.name);
  }
  if (directory + central.s.size() >= kZip32Limit)
    throw Error("zip: '" + path + "' would reach 4 GiB (zip64 is not written)");
  const uint32_t directory_size = uint32_t(central.s.size());
  central.u32(0x06054b50).u16(0).u16(0).u16(uint32_t(done.size())).u16(uint32_t(done.size()));
  central.u32(directory_size).u32(uint32_t(directory)).u16(0);
  out.write(central.s.data(), central.s.size());
  const uint64_t size = out.written();
  out.commit();
  return size;
}

}  // namespace flow4d::io
