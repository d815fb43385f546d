#include "cpu/heap_reuse.h"

#include <malloc.h>

#include <cstdlib>
#include <cstring>

namespace flow4d::cpu {

void keep_freed_memory_for_reuse() {
  static const bool once = [] {
    const char* tunables = std::getenv("GLIBC_TUNABLES");
    if (!tunables || !std::strstr(tunables, "glibc.malloc.")) {
      mallopt(M_MMAP_THRESHOLD, 32 << 20);
      mallopt(M_TRIM_THRESHOLD, 256 << 20);
    }
    return true;
  }();
  (void)once;
}

}  // namespace flow4d::cpu
