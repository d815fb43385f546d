#pragma once
// LZF, the compression of PCD's `binary_compressed` data and of h5py's compression='lzf' (HDF5 filter
// 32000): a stream of literal runs (control byte < 32: that many plus one bytes follow) and back references
// (length in the top 3 bits, extended by a byte when they are all set; offset in the low 5 bits and the
// next byte).
#include <cstdint>
#include <span>
#include <vector>

namespace flow4d::io {

// Decompresses `in` into exactly `size` bytes. Throws flow4d::Error on a truncated or inconsistent stream
// (a reference before the start, output longer or shorter than `size`).
std::vector<uint8_t> lzf_decompress(std::span<const uint8_t> in, size_t size);

// A valid LZF stream for `in` (greedy matching through a small hash table): for writing test files and
// converted sweeps.
std::vector<uint8_t> lzf_compress(std::span<const uint8_t> in);

// HDF5 filter 32000 as h5py defines it (each chunk one LZF stream; cd_values[2] the chunk's uncompressed
// bytes), registered with the HDF5 library: without it, a log h5py wrote with compression='lzf' cannot be
// read. Writes the same format (an HDF5 user in this process may ask for it). An LZF filter already
// registered (h5py's) is left in place. Once per process; any thread may call it.
void register_lzf_hdf5_filter();
constexpr int kLzfHdf5Filter = 32000;

}  // namespace flow4d::io
