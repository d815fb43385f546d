#include "formats/lzf.h"

#include <hdf5.h>

#include <algorithm>
#include <array>
#include <cstring>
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

namespace {

// HDF5's filter callback. Reading (H5Z_FLAG_REVERSE): *buf holds `nbytes` of one compressed chunk and is
// replaced by the chunk uncompressed. Writing: replaced by the LZF stream, unless that would not be
// smaller (h5py's rule: 0, and HDF5 stores that chunk as it is, the filter being optional). Returns the new
// size, 0 for failure (a failed read names the filter in the reader's message). No exception may cross
// into HDF5's C code.
size_t lzf_hdf5_filter(unsigned flags, size_t cd_nelmts, const unsigned cd_values[], size_t nbytes, size_t* buf_size,
                       void** buf) {
  try {
    const std::span<const uint8_t> in(static_cast<const uint8_t*>(*buf), nbytes);
    std::vector<uint8_t> out;
    if (flags & H5Z_FLAG_REVERSE) {
      // h5py's set_local stores the chunk's size: the stream itself does not say how long its output is.
      const size_t size = cd_nelmts >= 3 ? cd_values[2] : 0;
      if (size == 0) return 0;
      out = lzf_decompress(in, size);
    } else {
      out = lzf_compress(in);
      if (out.size() >= nbytes) return 0;
    }
    void* chunk = H5allocate_memory(out.size(), false);
    if (!chunk) return 0;
    std::memcpy(chunk, out.data(), out.size());
    H5free_memory(*buf);
    *buf = chunk;
    *buf_size = out.size();
    return out.size();
  } catch (...) {
    return 0;
  }
}

// At dataset creation, as h5py's filter does: cd_values = {filter version 4, h5py's version 261, the
// chunk's bytes}, the last what a reader needs to decompress.
herr_t lzf_hdf5_set_local(hid_t dcpl, hid_t type, hid_t) {
  unsigned flags = 0, values[8] = {};
  size_t count = std::size(values);
  if (H5Pget_filter_by_id2(dcpl, H5Z_filter_t(kLzfHdf5Filter), &flags, &count, values, 0, nullptr, nullptr) < 0)
    return -1;
  hsize_t dims[32];
  const int rank = H5Pget_chunk(dcpl, 32, dims);
  size_t bytes = H5Tget_size(type);
  if (rank <= 0 || bytes == 0) return -1;
  for (int i = 0; i < rank; ++i) bytes *= size_t(dims[i]);
  if (bytes > UINT32_MAX) return -1;
  values[0] = 4, values[1] = 261, values[2] = unsigned(bytes);
  return H5Pmodify_filter(dcpl, H5Z_filter_t(kLzfHdf5Filter), flags, std::max<size_t>(count, 3), values);
}

}  // namespace

void register_lzf_hdf5_filter() {
  static const bool registered = [] {
    // One already there (h5py's, in a Python process sharing this HDF5, or a plugin) is kept.
    if (H5Zfilter_avail(H5Z_filter_t(kLzfHdf5Filter)) > 0) return true;
    const H5Z_class2_t lzf = {H5Z_CLASS_T_VERS, H5Z_filter_t(kLzfHdf5Filter), 1, 1, "lzf", nullptr, lzf_hdf5_set_local,
                              lzf_hdf5_filter};
    return H5Zregister(&lzf) >= 0;
  }();
  (void)registered;  // a failure shows where it matters: the read of an LZF dataset names the filter
}

}  // namespace flow4d::io
