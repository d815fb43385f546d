// row_gemm_avx2 (cpu/row_gemm.h). Only this file's functions carry the target attribute and they use nothing
// but intrinsics and plain loops, so no inline or template function shared with the rest of the library
// is ever compiled for AVX2 (the linker could otherwise keep that copy for callers on any machine).
#include "cpu/row_gemm.h"

#include "flow4d/error.h"

#if defined(__x86_64__)
#include <immintrin.h>

namespace flow4d::cpu {

namespace {

// A tile of MR rows x 8 * NV columns held in registers while every input channel adds into it: per
// channel NV loads of W and MR broadcasts for MR * NV FMAs (6 x 2 uses 12 of the 16 ymm registers).
template <int MR, int NV>
__attribute__((target("avx2,fma"), always_inline)) inline void tile(const float* const* a, float* const* c,
                                                                    const float* w, int cin, int cout, int col) {
  __m256 acc[MR][NV];
  for (int r = 0; r < MR; ++r)
    for (int v = 0; v < NV; ++v) acc[r][v] = _mm256_loadu_ps(c[r] + col + 8 * v);
  for (int i = 0; i < cin; ++i) {
    const float* wi = w + size_t(i) * size_t(cout) + size_t(col);
    __m256 b[NV];
    for (int v = 0; v < NV; ++v) b[v] = _mm256_loadu_ps(wi + 8 * v);
    for (int r = 0; r < MR; ++r) {
      const __m256 ar = _mm256_broadcast_ss(a[r] + i);
      for (int v = 0; v < NV; ++v) acc[r][v] = _mm256_fmadd_ps(ar, b[v], acc[r][v]);
    }
  }
  for (int r = 0; r < MR; ++r)
    for (int v = 0; v < NV; ++v) _mm256_storeu_ps(c[r] + col + 8 * v, acc[r][v]);
}

template <int MR>
__attribute__((target("avx2,fma"))) void row_block(const float* const* a, float* const* c, const float* w, int cin,
                                                   int cout) {
  int col = 0;
  for (; col + 16 <= cout; col += 16) tile<MR, 2>(a, c, w, cin, cout, col);
  if (col < cout) tile<MR, 1>(a, c, w, cin, cout, col);  // cout % 16 == 8
}

bool repeats_a_row(float* const* c, size_t n = 6) {
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j)
      if (c[i] == c[j]) return true;
  return false;
}

}  // namespace

__attribute__((target("avx2,fma"))) void row_gemm_avx2(const float* const* a_rows, float* const* c_rows, size_t n,
                                                       const float* w, int cin, int cout) {
  constexpr size_t kRows = 6;
  size_t r = 0;
  for (; r + kRows <= n; r += kRows) {
    if (repeats_a_row(c_rows + r)) {  // one tile would add twice into a register copy of the row: go row by row
      for (size_t q = r; q < r + kRows; ++q) row_block<1>(a_rows + q, c_rows + q, w, cin, cout);
      continue;
    }
    row_block<6>(a_rows + r, c_rows + r, w, cin, cout);
  }
  if (n - r > 1 && repeats_a_row(c_rows + r, n - r)) {
    for (; r < n; ++r) row_block<1>(a_rows + r, c_rows + r, w, cin, cout);
    return;
  }
  switch (n - r) {
    case 5:
      row_block<5>(a_rows + r, c_rows + r, w, cin, cout);
      break;
    case 4:
      row_block<4>(a_rows + r, c_rows + r, w, cin, cout);
      break;
    case 3:
      row_block<3>(a_rows + r, c_rows + r, w, cin, cout);
      break;
    case 2:
      row_block<2>(a_rows + r, c_rows + r, w, cin, cout);
      break;
    case 1:
      row_block<1>(a_rows + r, c_rows + r, w, cin, cout);
      break;
    default:
      break;
  }
}

namespace {

// A tile of MR weight rows (input channels i .. i + MR - 1) x 8 * NV columns, summed over the rows r of
// one chunk in order: per row NV loads of b and MR broadcasts of a for MR * NV FMAs.
template <int MR, int NV>
__attribute__((target("avx2,fma"), always_inline)) inline void outer_tile(const float* const* a, const float* const* b,
                                                                          size_t n, float* dw, int cout, int i,
                                                                          int col) {
  __m256 acc[MR][NV];
  for (int m = 0; m < MR; ++m)
    for (int v = 0; v < NV; ++v) acc[m][v] = _mm256_loadu_ps(dw + size_t(i + m) * size_t(cout) + size_t(col + 8 * v));
  for (size_t r = 0; r < n; ++r) {
    __m256 bv[NV];
    for (int v = 0; v < NV; ++v) bv[v] = _mm256_loadu_ps(b[r] + col + 8 * v);
    for (int m = 0; m < MR; ++m) {
      const __m256 am = _mm256_broadcast_ss(a[r] + i + m);
      for (int v = 0; v < NV; ++v) acc[m][v] = _mm256_fmadd_ps(am, bv[v], acc[m][v]);
    }
  }
  for (int m = 0; m < MR; ++m)
    for (int v = 0; v < NV; ++v) _mm256_storeu_ps(dw + size_t(i + m) * size_t(cout) + size_t(col + 8 * v), acc[m][v]);
}

template <int MR>
__attribute__((target("avx2,fma"))) void outer_rows(const float* const* a, const float* const* b, size_t n, float* dw,
                                                    int cout, int i) {
  int col = 0;
  for (; col + 16 <= cout; col += 16) outer_tile<MR, 2>(a, b, n, dw, cout, i, col);
  if (col < cout) outer_tile<MR, 1>(a, b, n, dw, cout, i, col);
}

}  // namespace

__attribute__((target("avx2,fma"))) void outer_sum_avx2(const float* const* a_rows, const float* const* b_rows,
                                                        size_t n, float* dw, int cin, int cout) {
  // Chunks of rows small enough that their a and b rows stay in cache while every tile of dw passes
  // over them; the chunks add in order, so every dw entry sums its rows in order r = 0 .. n - 1.
  constexpr size_t kChunk = 128;
  for (size_t first = 0; first < n; first += kChunk) {
    const size_t rows = n - first < kChunk ? n - first : kChunk;
    const float* const* a = a_rows + first;
    const float* const* b = b_rows + first;
    int i = 0;
    for (; i + 6 <= cin; i += 6) outer_rows<6>(a, b, rows, dw, cout, i);
    switch (cin - i) {
      case 5:
        outer_rows<5>(a, b, rows, dw, cout, i);
        break;
      case 4:
        outer_rows<4>(a, b, rows, dw, cout, i);
        break;
      case 3:
        outer_rows<3>(a, b, rows, dw, cout, i);
        break;
      case 2:
        outer_rows<2>(a, b, rows, dw, cout, i);
        break;
      case 1:
        outer_rows<1>(a, b, rows, dw, cout, i);
        break;
      default:
        break;
    }
  }
}

__attribute__((target("avx2,fma"))) void epilogue_rows_avx2(float* const* rows, size_t n, int cols,
                                                            const float* const* residual, const float* bias, int act,
                                                            float slope) {
  const __m256 zero = _mm256_setzero_ps(), s = _mm256_set1_ps(slope);
  for (size_t r = 0; r < n; ++r) {
    float* y = rows[r];
    const float* res = residual ? residual[r] : nullptr;
    for (int j = 0; j < cols; j += 8) {
      __m256 v = _mm256_loadu_ps(y + j);
      if (res) v = _mm256_add_ps(v, _mm256_loadu_ps(res + j));
      if (bias) v = _mm256_add_ps(v, _mm256_loadu_ps(bias + j));
      // max(0, v) returns v when v is NaN, as v < 0 ? 0 : v does: a NaN is not hidden.
      if (act == 1) v = _mm256_max_ps(zero, v);
      if (act == 2) v = _mm256_blendv_ps(_mm256_mul_ps(v, s), v, _mm256_cmp_ps(v, zero, _CMP_GE_OQ));
      _mm256_storeu_ps(y + j, v);
    }
  }
}

}  // namespace flow4d::cpu

#else  // no AVX2 on this architecture: avx2_fma_available() is false and nothing calls this
namespace flow4d::cpu {
void row_gemm_avx2(const float* const*, float* const*, size_t, const float*, int, int) {
  throw Error("row_gemm_avx2: not an x86-64 build");
}
void outer_sum_avx2(const float* const*, const float* const*, size_t, float*, int, int) {
  throw Error("outer_sum_avx2: not an x86-64 build");
}
void epilogue_rows_avx2(float* const*, size_t, int, const float* const*, const float*, int, float) {
  throw Error("epilogue_rows_avx2: not an x86-64 build");
}
}  // namespace flow4d::cpu
#endif
