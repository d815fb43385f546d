#include "ops/sparse_conv.h"

#include <algorithm>

#include "flow4d/error.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

namespace {
constexpr uint32_t kRowsPerInvocation = 16;  // ROWS in sparse_conv.comp
constexpr uint32_t kInvocations = 32;        // per workgroup: 8 x 4 for 64 channels (docs/principles.md, measured lavapipe facts)

uint32_t epilogue_code(const Epilogue& e, bool has_bias) {
  switch (e.act) {
    case ref::Activation::ReLU: return 2;
    case ref::Activation::LeakyReLU: return 3;
    default: return has_bias ? 1 : 0;
  }
}
}  // namespace

void sparse_conv(vk::Sequence& seq, std::span<const ConvTerm> terms, uint32_t n_out, uint32_t cout,
                 const Epilogue& epilogue, vk::Buffer& y) {
  vk::Context& ctx = seq.context();
  const auto& lim = ctx.limits();
  if (terms.empty()) throw Error("sparse_conv needs at least one input");
  if (cout == 0 || cout % 8) throw Error("sparse_conv: output channels must be a multiple of 8, got " + std::to_string(cout));
  if (y.size() < uint64_t(n_out) * cout * 4) throw Error("sparse_conv: output buffer too small");
  if (epilogue.bias && epilogue.bias->size() < cout * 4u) throw Error("sparse_conv: bias shorter than the output channels");
  if (n_out == 0) return;

  const uint32_t wg_x = std::min(cout / 8, 8u), wg_y = kInvocations / wg_x;
  const uint32_t rows_per_group = wg_y * kRowsPerInvocation;
  vk::Buffer* bias = epilogue.bias;
  if (!bias && epilogue.act != ref::Activation::None) {  // activation without bias: add zeros
    bias = &seq.scratch(cout * 4);
    seq.fill(*bias, 0);
  }
  for (size_t j = 0; j < terms.size(); ++j) {
    const ConvTerm& t = terms[j];
    const uint32_t K = t.map ? t.map->K : 1;
    if (t.map && t.map->n_out != n_out) throw Error("sparse_conv: kernel map has " + std::to_string(t.map->n_out) +
                                                    " output rows, expected " + std::to_string(n_out));
    if (t.w->size() < uint64_t(K) * t.cin * cout * 4) throw Error("sparse_conv: weight buffer smaller than K x Cin x Cout");
    if (t.x->size() > lim.max_storage_buffer_range)
      throw Error("sparse_conv: an input of " + std::to_string(t.x->size() >> 20) + " MiB exceeds this device's " +
                  "maxStorageBufferRange; split its channels into several inputs");
    const bool last = j + 1 == terms.size();
    const uint32_t code = last ? epilogue_code(epilogue, bias != nullptr) : 0;
    vk::Kernel& k = ctx.kernel("sparse_conv", {wg_x, wg_y, t.cin, cout, K, t.map ? 0u : 1u, j > 0 ? 1u : 0u, code,
                                               vk::spec_float(epilogue.slope)});
    // Output rows in ranges whose y and map bindings fit the device limits; 256-row steps keep offsets aligned.
    uint64_t rows = std::min<uint64_t>(lim.max_storage_buffer_range / (uint64_t(cout) * 4),
                                       lim.max_storage_buffer_range / (uint64_t(K) * 4));
    rows = std::min<uint64_t>(rows, uint64_t(lim.max_workgroup_count[1]) * rows_per_group);
    rows = std::max<uint64_t>(256, rows - rows % 256);
    for (uint64_t first = 0; first < n_out; first += rows) {
      const uint64_t count = std::min<uint64_t>(rows, n_out - first);
      vk::Buffer& table = t.map ? *t.map->table : *t.w;  // identity: any buffer fills the unused binding
      const vk::BufferRange table_range = t.map ? vk::BufferRange(table, first * K * 4, count * K * 4) : vk::BufferRange(table);
      struct Push { uint32_t n_out; };
      seq.dispatch(k, {*t.x, table_range, *t.w, bias ? *bias : *t.w, {y, first * cout * 4, count * cout * 4}},
                   Push{uint32_t(count)}, cout / 8 / wg_x, uint32_t((count + rows_per_group - 1) / rows_per_group), 1,
                   "sparse conv");
    }
  }
}

uint64_t conv_flops(const ref::KernelMap& map, uint32_t cin, uint32_t cout) {
  const uint64_t pairs = std::count_if(map.table.begin(), map.table.end(), [](int32_t i) { return i >= 0; });
  return 2 * pairs * cin * cout;
}

}  // namespace flow4d::ops
