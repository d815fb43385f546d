#include "cpu/row_gemm.h"

#include <atomic>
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

namespace {
struct Configured {
  std::atomic<bool> set{false};
  std::atomic<CpuKernels> kernels{CpuKernels::eigen};
  std::atomic<bool> tune_malloc{true};
};
Configured& configured() {
  static Configured c;
  return c;
}
}  // namespace

void configure(const CpuSettings& settings) {
  configured().kernels = settings.kernels;
  configured().tune_malloc = settings.tune_malloc;
  configured().set = true;
}

CpuKernels cpu_kernels() {
  if (configured().set) return configured().kernels;
  return avx2_fma_available() ? CpuKernels::avx2 : CpuKernels::eigen;
}

bool malloc_tuning_allowed() { return !configured().set || configured().tune_malloc; }

CpuKernels kernels_from_name(const std::string& name) {
  if (name.empty()) return avx2_fma_available() ? CpuKernels::avx2 : CpuKernels::eigen;
  if (name == "eigen") return CpuKernels::eigen;
  if (name == "avx2") {
    if (!avx2_fma_available()) throw Error("FLOW4D_CPU_KERNELS=avx2: this processor has no AVX2 with FMA");
    return CpuKernels::avx2;
  }
  throw Error("FLOW4D_CPU_KERNELS='" + name + "': use eigen or avx2");
}

const char* cpu_kernels_name(CpuKernels k) { return k == CpuKernels::avx2 ? "avx2+fma" : "eigen"; }

}  // namespace flow4d::cpu
