#include "formats/lzf.h"

#include <array>
#include <string>

#include "flow4d/error.h"

namespace flow4d::io {

std::vector<uint8_t> lzf_decompress(std::span<const uint8_t> in, size_t size) {
  std::vector<uint8_t> out;
  out.reserve(size);
  size_t i = 0;
  auto fail = [&](const char* why) {
    throw Error(std::string("corrupt LZF data: ") + why + " at byte " + std::to_string(i));
  };
  while (i < in.size()) {
    const uint32_t ctrl = in[i++];
    if (ctrl < 32) {  // a literal run of ctrl + 1 bytes
      const size_t n = ctrl + 1;
      if (i + n > in.size()) fail("literal run past the end");
      if (out.size() + n > size) fail("more data than declared");
      out.insert(out.end(), in.begin() + ptrdiff_t(i), in.begin() + ptrdiff_t(i + n));
      i += n;
      continue;
    }
    size_t len = ctrl >> 5;
    if (len == 7) {
      if (i >= in.size()) fail("reference length past the end");
      len += in[i++];
    }
    if (i >= in.size()) fail("reference offset past the end");
    const size_t back = ((ctrl & 0x1f) << 8) + in[i++] + 1;
    len += 2;
    if (back > out.size()) fail("reference before the start");
    if (out.size() + len > size) fail("more data than declared");
    const size_t from = out.size() - back;
    for (size_t k = 0; k < len; ++k) out.push_back(out[from + k]);  // may overlap what it writes
  }
  if (out.size() != size)
    throw Error("corrupt LZF data: " + std::to_string(out.size()) + " bytes, declared " + std::to_string(size));
  return out;
}

std::vector<uint8_t> lzf_compress(std::span<const uint8_t> in) {
  std::vector<uint8_t> out;
  std::vector<uint8_t> literal;
  auto flush = [&] {
    for (size_t k = 0; k < literal.size(); k += 32) {
      const size_t n = std::min<size_t>(32, literal.size() - k);
      out.push_back(uint8_t(n - 1));
      out.insert(out.end(), literal.begin() + ptrdiff_t(k), literal.begin() + ptrdiff_t(k + n));
    }
    literal.clear();
  };
  constexpr size_t kMaxBack = 8192, kMaxLen = 264;
  std::array<int64_t, 4096> last{};
  last.fill(-1);
  size_t i = 0;
  while (i < in.size()) {
    size_t len = 0, back = 0;
    if (i + 3 <= in.size()) {
      const uint32_t h = ((uint32_t(in[i]) << 16 | uint32_t(in[i + 1]) << 8 | in[i + 2]) * 2654435761u) >> 20;
      const int64_t j = last[h];
      last[h] = int64_t(i);
      if (j >= 0 && i - size_t(j) <= kMaxBack) {
        while (i + len < in.size() && len < kMaxLen && in[size_t(j) + len] == in[i + len]) ++len;
        back = i - size_t(j);
      }
    }
    if (len < 3) {
      literal.push_back(in[i++]);
      continue;
    }
    flush();
    const size_t l = len - 2, off = back - 1;
    if (l < 7) {
      out.push_back(uint8_t(l << 5 | off >> 8));
    } else {
      out.push_back(uint8_t(7 << 5 | off >> 8));
      out.push_back(uint8_t(l - 7));
    }
    out.push_back(uint8_t(off & 0xff));
    i += len;
  }
  flush();
  return out;
}

}  // namespace flow4d::io
