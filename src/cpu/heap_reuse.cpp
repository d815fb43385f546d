#include "cpu/heap_reuse.h"

#include <malloc.h>

#include "cpu/row_gemm.h"

namespace flow4d::cpu {

void keep_freed_memory_for_reuse() {
  static const bool once = [] {
    if (malloc_tuning_allowed()) {
      mallopt(M_MMAP_THRESHOLD, 32 << 20);
      mallopt(M_TRIM_THRESHOLD, 256 << 20);
    }
    return true;
  }();
  (void)once;
}

}  // namespace flow4d::cpu
