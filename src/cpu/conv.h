#pragma once
// The CPU executor's sparse conv: ref::sparse_conv (host_ref/sparse_conv.h, the definition) with Eigen's
// kernels, or the same conv through row_gemm_avx2 where the processor has AVX2 with FMA and the output
// channels are a multiple of 8. The two agree up to rounding (the FMA rounds once, and the sums run in
// another order); RowGemmTest holds the AVX2 path to the definition.
#include <span>

#include "cpu/map_pairs.h"
#include "cpu/row_gemm.h"
#include "host_ref/sparse_conv.h"

namespace flow4d::cpu {

// y = sparse_conv(terms, epi) with `kernels`. `pairs`, if not empty, holds one entry per term: the pair
// lists of its map (map_pairs), or null, where the AVX2 path then finds each block's pairs in the table.
// Refuses avx2 kernels on a processor without AVX2 and FMA.
RowMatrix sparse_conv(std::span<const ConvTerm> terms, const Epilogue& epi, CpuKernels kernels,
                      std::span<const MapPairs* const> pairs = {});

}  // namespace flow4d::cpu
