#include "cpu/map_pairs.h"

#include <algorithm>

#include "core/parallel.h"

namespace flow4d::cpu {

namespace {

// Block b's pairs into `block`, through the thread's scratch tables `out`, `in` and `count`.
void pairs_of_block(const KernelMap& m, int64_t b, std::vector<int32_t>& out, std::vector<int32_t>& in,
                    std::vector<uint32_t>& count, MapPairs::Block& block) {
  const int64_t n = m.n_out, first = b * kConvBlockRows, last = std::min(n, first + kConvBlockRows);
  std::fill(count.begin(), count.end(), 0u);
  for (int64_t o = first; o < last; ++o)
    for (uint32_t k = 0; k < m.K; ++k) {
      const int32_t i = m.at(uint32_t(o), k);
      const size_t at = size_t(k) * (kConvBlockRows + 1) + count[k];
      out[at] = int32_t(o);
      in[at] = i;
      count[k] += i >= 0;
    }
  block.begin.assign(m.K + 1, 0);
  for (uint32_t k = 0; k < m.K; ++k) block.begin[k + 1] = block.begin[k] + count[k];
  block.out.resize(block.begin[m.K]);
  block.in.resize(block.begin[m.K]);
  for (uint32_t k = 0; k < m.K; ++k) {
    const size_t from = size_t(k) * (kConvBlockRows + 1);
    std::copy_n(out.begin() + from, count[k], block.out.begin() + block.begin[k]);
    std::copy_n(in.begin() + from, count[k], block.in.begin() + block.begin[k]);
  }
}

}  // namespace

MapPairs map_pairs(const KernelMap& m) {
  MapPairs p;
  p.n_out = m.n_out;
  p.K = m.K;
  const int64_t n = m.n_out, blocks = (n + kConvBlockRows - 1) / kConvBlockRows;
  p.blocks.resize(size_t(blocks));
  core::ParallelErrors errors;  // 50 M points' pairs can exceed memory: a bad_alloc must reach the caller
#pragma omp parallel
  {
    // Per offset, room for every row of a block: each entry is written whether or not it is a pair and
    // the offset's count moves on only for a pair, so the walk over the table has no branch on it.
    std::vector<int32_t> out, in;
    std::vector<uint32_t> count;
    errors.run([&] {
      out.resize(size_t(m.K) * (kConvBlockRows + 1));
      in.resize(out.size());
      count.resize(m.K);
    });
#pragma omp for schedule(dynamic)
    for (int64_t b = 0; b < blocks; ++b) errors.run([&] { pairs_of_block(m, b, out, in, count, p.blocks[size_t(b)]); });
  }
  errors.rethrow();
  return p;
}

}  // namespace flow4d::cpu
