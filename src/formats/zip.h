#pragma once
// A zip archive of stored (uncompressed) entries, the container the Argoverse 2 test server takes:
// written through AtomicFile, so a failure leaves no archive behind. Entries are read one at a time.
#include <string>
#include <vector>

#include "io/output_path.h"

namespace flow4d::io {

struct ZipEntry {
  std::string name;    // path inside the archive, '/'-separated
  std::string source;  // file whose bytes it holds
};

// Refuses archives that would need zip64 (an entry or the whole archive of 4 GiB or more, or 65535
// entries or more), naming the limit. Returns the archive's size in bytes.
uint64_t write_zip(const std::string& path, const std::vector<ZipEntry>& entries, Existing existing);

// CRC-32 (the zip / PNG polynomial), exposed for tests.
uint32_t crc32(const void* data, size_t bytes, uint32_t crc = 0);

}  // namespace flow4d::io
