#include "cpu/row_gemm.h"

#include <cstdlib>
#include <cstring>
#include <string>

#include "flow4d/error.h"

namespace flow4d::cpu {

bool avx2_fma_available() {
#if defined(__x86_64__)
  static const bool yes = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return yes;
#else
  return false;
#endif
}

CpuKernels cpu_kernels() {
  static const CpuKernels chosen = [] {
    const char* v = std::getenv("FLOW4D_CPU_KERNELS");
    if (!v || !*v) return avx2_fma_available() ? CpuKernels::avx2 : CpuKernels::eigen;
    if (std::strcmp(v, "eigen") == 0) return CpuKernels::eigen;
    if (std::strcmp(v, "avx2") == 0) {
      if (!avx2_fma_available()) throw Error("FLOW4D_CPU_KERNELS=avx2: this processor has no AVX2 with FMA");
      return CpuKernels::avx2;
    }
    throw Error(std::string("FLOW4D_CPU_KERNELS='") + v + "': use eigen or avx2");
  }();
  return chosen;
}

const char* cpu_kernels_name(CpuKernels k) { return k == CpuKernels::avx2 ? "avx2+fma" : "eigen"; }

}  // namespace flow4d::cpu
