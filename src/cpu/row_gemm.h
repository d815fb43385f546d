#pragma once
// The CPU executor's convs in two builds: Eigen's products (the default build targets baseline x86-64,
// SSE2, so these run anywhere) and, where the processor has AVX2 with FMA, row_gemm_avx2, chosen at run
// time: a binary compiled for AVX2 throughout would stop with an illegal instruction on a machine without
// it. Both give the same conv up to rounding (the FMA rounds once, and the sums run in another order);
// tests/row_gemm_test.cpp holds the AVX2 path to the Eigen one.
#include <cstddef>
#include <string>

namespace flow4d::cpu {

enum class CpuKernels { eigen, avx2 };

// The CPU executor's process-wide choices, made once at the API edge from the runtime options
// (FLOW4D_CPU_KERNELS, GLIBC_TUNABLES): like a thread count, they belong to the process, not to one
// network, and training's convs read them as the executor's do.
struct CpuSettings {
  CpuKernels kernels = CpuKernels::eigen;
  bool tune_malloc = true;  // heap_reuse.h: raise glibc's thresholds (not where the user set them)
};
void configure(const CpuSettings& settings);
// The configured kernels; before any configure(), the processor's best.
CpuKernels cpu_kernels();
// "" -> the processor's best; "eigen"; "avx2", refused with an error on a processor without AVX2 and FMA.
CpuKernels kernels_from_name(const std::string& name);
bool malloc_tuning_allowed();
bool avx2_fma_available();
const char* cpu_kernels_name(CpuKernels k);

// For r < n: c_rows[r][0 .. cout) += sum_i a_rows[r][i] * w[i * cout .. (i + 1) * cout), i < cin, with w
// cin x cout row-major: the rows a conv gathers through one offset and the output rows they add to, with
// no copy either way. A row's sums run in channel order i = 0 .. cin - 1, one FMA each, so its result does
// not depend on n or on the other rows. A row named twice gets both sums, in list order. Needs
// avx2_fma_available() and cout % 8 == 0.
void row_gemm_avx2(const float* const* a_rows, float* const* c_rows, size_t n, const float* w, int cin, int cout);

// dw += sum_r a_rows[r]^T b_rows[r] for r < n: dw[i * cout + j] += a_rows[r][i] * b_rows[r][j], i < cin,
// j < cout, dw cin x cout row-major; the weight gradient of the rows one offset pairs. Each entry sums its
// rows in order r = 0 .. n - 1, one FMA each. Needs avx2_fma_available() and cout % 8 == 0.
void outer_sum_avx2(const float* const* a_rows, const float* const* b_rows, size_t n, float* dw, int cin, int cout);

// For r < n, in place: rows[r] = act((rows[r] + residual[r]) + bias) over cols values (residual and bias
// optional, nullptr), act 0 none, 1 ReLU, 2 LeakyReLU with `slope`: the same operations in the same order
// as ref::apply_epilogue, so the same bits. Needs avx2_fma_available() and cols % 8 == 0.
void epilogue_rows_avx2(float* const* rows, size_t n, int cols, const float* const* residual, const float* bias,
                        int act, float slope);

}  // namespace flow4d::cpu
