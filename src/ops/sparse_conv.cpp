#include "ops/sparse_conv.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "flow4d/error.h"
#include "ops/conv_order.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

std::string ConvVariant::name() const {
  const std::string c = cols == 0 ? "" : "c" + std::to_string(cols);
  return "r" + std::to_string(rows) + c + "w" + std::to_string(invocations) + (ordered ? "o" : "n");
}

const std::vector<ConvVariant>& conv_variants() {
  static const std::vector<ConvVariant> all = [] {
    std::vector<ConvVariant> v = {ConvVariant{}};
    for (bool ordered : {true, false})
      for (uint32_t rows : {8u, 16u, 32u})
        for (uint32_t invocations : {32u, 64u, 128u})
          if (!(ConvVariant{rows, invocations, ordered} == v[0])) v.push_back({rows, invocations, ordered});
    // Row lanes (ConvVariant::cols): rows x cols accumulators per invocation, at most 512.
    for (uint32_t cols : {16u, 32u})
      for (uint32_t rows : {4u, 8u, 16u, 32u})
        for (uint32_t invocations : {32u, 64u, 128u})
          if (rows * cols <= 512) v.push_back({rows, invocations, true, cols});
    return v;
  }();
  return all;
}

ConvVariant default_conv_variant(const vk::Context& ctx) {
  if (const std::string& name = ctx.runtime().conv_variant; !name.empty()) {
    try {
      return conv_variant_from_name(name);
    } catch (const Error&) {
      throw Error("FLOW4D_CONV_VARIANT='" + name +
                  "' is not a conv variant (`flow4d tune` lists them; e.g. r16w32o, r8c32w64o)");
    }
  }
  if (ctx.info().type == "CPU") return {8, 64, true, 32};
  return {};
}

namespace {
uint32_t classic_blocks_along_x(uint32_t cout) { return std::min(cout / 8, 8u); }
}  // namespace

uint32_t conv_skip_rows(const ConvVariant& v, uint32_t cout, uint32_t subgroup) {
  subgroup = std::max(subgroup, 1u);
  if (v.cols > 0) return v.rows * subgroup;
  return v.rows * std::max(1u, subgroup / classic_blocks_along_x(std::max(cout, 8u)));
}

ConvVariant conv_variant_from_name(const std::string& name) {
  for (const ConvVariant& v : conv_variants())
    if (v.name() == name) return v;
  throw Error("unknown conv variant '" + name + "'");
}

namespace {

uint32_t epilogue_code(const Epilogue& e, bool has_bias) {
  switch (e.act) {
    case core::Activation::ReLU:
      return 2;
    case core::Activation::LeakyReLU:
      return 3;
    default:
      return has_bias ? 1 : 0;
  }
}
}  // namespace

namespace {
// How a variant lays a conv over the workgroups (both conv shaders read the same constants).
struct ConvLayout {
  uint32_t wg_x, wg_y, rows, cols;  // workgroup shape, rows and output channels per invocation
  bool row_lanes;                   // x takes the row groups (ConvVariant::cols > 0)

  // Output rows a workgroup covers: its extent along the rows' axis times each invocation's rows.
  uint32_t rows_per_group() const { return (row_lanes ? wg_x : wg_y) * rows; }
  // The most rows one dispatch takes within the workgroup count along the rows' axis, a multiple of 256
  // so that every later run stays aligned.
  uint64_t most_rows(const vk::Context& ctx) const {
    const uint64_t most = uint64_t(ctx.limits().max_workgroup_count[row_lanes ? 0 : 1]) * rows_per_group();
    return most - most % 256;
  }
  // The workgroup counts for `count` output rows of `cout` channels.
  void groups(uint32_t count, uint32_t cout, uint32_t& gx, uint32_t& gy) const {
    const uint32_t row_groups = (count + rows_per_group() - 1) / rows_per_group();
    gx = row_lanes ? row_groups : cout / cols / wg_x;
    gy = row_lanes ? cout / cols : row_groups;
  }
};

ConvLayout layout_of(const ConvVariant& variant, uint32_t cout) {
  const bool row_lanes = variant.cols > 0;
  uint32_t cols = row_lanes ? variant.cols : 8;
  while (cout % cols) cols /= 2;  // cout is a multiple of 8
  const uint32_t wg_x = row_lanes ? variant.invocations : classic_blocks_along_x(cout);
  return {wg_x, variant.invocations / wg_x, variant.rows, cols, row_lanes};
}

// One pass of one term over a window of its input rows, recorded in output runs whose y and map bindings
// (and, for an identity conv, x rows) fit the device limits; 256-row steps keep offsets aligned.
struct ConvPass {
  const ConvTerm* term;
  vk::ElementRange input;    // rows of term->x bound in this pass (unused by identity convs)
  bool whole_input;          // one window: bind x whole
  vk::ElementRange offsets;  // kernel offsets whose weights are bound in this pass
  bool whole_weights;
  vk::Buffer* order;     // the rows' visiting order (ops/conv_order.h), or null: natural
  uint32_t group_first;  // first offset of the order's group: bit 0 of its masks
  ConvLayout layout;
  bool accumulate;
  uint32_t epilogue;
};

// Where one pass reads its running sums from and writes to, and in which storage (ConvStorage).
struct PassTarget {
  const ConvStorage* storage;
  vk::Buffer* y;  // written
  bool y_half;
  vk::Buffer* partial;  // read when accumulating (half only; float32)
};

uint32_t bytes_of(bool half) { return half ? 2 : 4; }

vk::Kernel& pass_kernel(vk::Context& ctx, const ConvPass& pass, uint32_t cout, float slope, const PassTarget& to) {
  const ConvTerm& t = *pass.term;
  const ConvLayout& l = pass.layout;
  std::vector<uint32_t> spec = {l.wg_x,
                                l.wg_y,
                                t.cin,
                                cout,
                                t.map ? t.map->K : 1u,
                                t.map ? 0u : 1u,
                                pass.accumulate ? 1u : 0u,
                                pass.epilogue,
                                vk::spec_float(slope),
                                pass.order ? 1u : 0u,
                                l.rows,
                                t.x_half ? 1u : 0u,
                                to.y_half ? 1u : 0u,
                                l.cols / 4,  // 11, 12: float16 shader only
                                l.row_lanes ? 1u : 0u,
                                pass.order && spreads_row_groups(ctx) ? 1u : 0u};
  return ctx.kernel(to.storage->half ? shaders::sparse_conv_f16 : shaders::sparse_conv, spec);
}

void record_pass(vk::Sequence& seq, const ConvPass& pass, uint32_t n_out, uint32_t cout, vk::Buffer* bias, float slope,
                 const PassTarget& to, const LiveRows& live) {
  vk::Context& ctx = seq.context();
  const ConvTerm& t = *pass.term;
  const uint32_t K = t.map ? t.map->K : 1;
  const bool half = to.storage->half;
  const uint32_t x_bytes = bytes_of(t.x_half), w_bytes = bytes_of(half), y_bytes = bytes_of(to.y_half);
  vk::Kernel& k = pass_kernel(ctx, pass, cout, slope, to);
  // Output runs: within the binding limit for y, the map and (identity) x, and within the workgroup
  // count along the rows' axis.
  const uint64_t most_rows = pass.layout.most_rows(ctx);
  std::vector<vk::ElementRange> runs;
  for (const vk::ElementRange& r : t.map ? vk::row_ranges(ctx, n_out, {uint64_t(cout) * 4, uint64_t(K) * 4})
                                         : vk::row_ranges(ctx, n_out, {uint64_t(cout) * 4, uint64_t(t.cin) * x_bytes}))
    for (uint64_t f = 0; f < r.count; f += most_rows) runs.push_back({r.first + f, std::min(most_rows, r.count - f)});
  struct Push {
    uint32_t n_out, in_first, in_count, k_first, k_count, w_first, group_first, row_base, live_index;
  };
  const uint32_t live_index = live ? live.index : UINT32_MAX;
  const uint64_t k_bytes = uint64_t(t.cin) * cout * w_bytes;
  const vk::BufferRange w = pass.whole_weights ? vk::BufferRange(*t.w) : vk::rows_of(*t.w, pass.offsets, k_bytes);
  const uint32_t k_first = uint32_t(pass.offsets.first), k_count = uint32_t(pass.offsets.count);
  if (pass.order) runs = {{0, n_out}};  // uses_row_orders: one binding, one dispatch
  for (const vk::ElementRange& run : runs) {
    const uint32_t count = uint32_t(run.count);
    const vk::BufferRange x = !t.map             ? vk::rows_of(*t.x, run, t.cin * x_bytes)
                              : pass.whole_input ? vk::BufferRange(*t.x)
                                                 : vk::rows_of(*t.x, pass.input, t.cin * x_bytes);
    const uint32_t w_first = pass.whole_weights ? 0 : k_first;
    const uint32_t row_base = uint32_t(run.first);
    const Push push = t.map ? Push{count,
                                   uint32_t(pass.input.first),
                                   uint32_t(pass.input.count),
                                   k_first,
                                   k_count,
                                   w_first,
                                   pass.group_first,
                                   row_base,
                                   live_index}
                            : Push{count, 0, count, k_first, k_count, w_first, 0, row_base, live_index};
    const vk::BufferRange table = t.map ? vk::rows_of(*t.map->table, run, K * 4) : w;  // identity: unused binding
    const vk::BufferRange order = pass.order ? vk::BufferRange(*pass.order) : w;       // natural: unused binding
    const vk::BufferRange b = bias ? vk::BufferRange(*bias) : w, y = vk::rows_of(*to.y, run, cout * y_bytes);
    uint32_t gx, gy;
    pass.layout.groups(count, cout, gx, gy);
    const vk::BufferRange partial = pass.accumulate ? vk::rows_of(*to.partial, run, cout * 4) : w;  // else unused
    const vk::BufferRange counts = live ? vk::BufferRange(*live.counts) : w;  // no live count: unused
    if (half)
      seq.dispatch(k, {x, table, w, b, y, order, partial, counts}, push, gx, gy, 1, "sparse conv");
    else
      seq.dispatch(k, {x, table, w, b, y, order, counts}, push, gx, gy, 1, "sparse conv");
  }
}

struct OffsetPass {
  vk::ElementRange offsets;
  bool whole_weights;
  vk::Buffer* order;
  uint32_t group_first;
};

// The runs of offsets a term is computed in, in ascending order: per offset group when the map's rows are
// walked in group orders, and within that, runs whose weights fit one binding (only on a device capped for
// tests: Flow4D's largest is 1.8 MiB). Continuing the sums offset by offset keeps every bit.
std::vector<OffsetPass> offset_passes(vk::Context& ctx, const ConvTerm& t, uint32_t cout, bool ordered,
                                      uint32_t rows_per_group, uint32_t w_bytes) {
  const uint32_t K = t.map ? t.map->K : 1;
  const std::vector<vk::ElementRange> weight_runs = vk::row_ranges(ctx, K, {uint64_t(t.cin) * cout * w_bytes});
  const bool whole_weights = weight_runs.size() == 1;
  std::vector<OffsetPass> passes;
  if (!t.map || !ordered || !uses_row_orders(ctx, *t.map, cout, rows_per_group)) {
    for (const vk::ElementRange& r : weight_runs) passes.push_back({r, whole_weights, nullptr, 0});
    return passes;
  }
  for (const RowOrder& order : t.map->orders)
    for (const vk::ElementRange& r : weight_runs) {
      const uint64_t first = std::max<uint64_t>(r.first, order.group.first);
      const uint64_t end = std::min<uint64_t>(r.first + r.count, order.group.first + order.group.count);
      if (first < end) passes.push_back({{first, end - first}, whole_weights, order.pairs.get(), order.group.first});
    }
  return passes;
}

// Half storage: a float32 y holds its own running sums; a float16 y is written by the last pass only, the
// earlier ones sum into `partial`.
PassTarget pass_target(const ConvStorage& st, vk::Buffer& y, bool first, bool last) {
  if (!st.half || !st.y_half) return {&st, &y, false, &y};
  if (first && last) return {&st, &y, true, nullptr};  // one pass: no running sums to read
  if (!st.partial) throw Error("sparse_conv: a float16 output computed in several passes needs ConvStorage::partial");
  return {&st, last ? &y : st.partial, last, st.partial};
}

// FLOW4D_CONV_TERMS=passes computes a conv over several 1x1 inputs term by term, as before the one-dispatch
// shader: for measuring what it buys, and for the test that holds the two to the same bits. Read per call.
bool fused_terms_enabled(const vk::Context& ctx) {
  const std::string& v = ctx.runtime().conv_terms;
  if (v.empty() || v == "fused") return true;
  if (v == "passes") return false;
  throw Error("FLOW4D_CONV_TERMS='" + v + "': use fused or passes");
}

// 2 to 4 identity terms in float32 with channel counts in whole vec4s take sparse_conv_terms.comp.
bool fusable(vk::Context& ctx, std::span<const ConvTerm> terms, uint32_t cout, const ConvStorage& st) {
  if (terms.size() < 2 || terms.size() > 4 || st.half || !fused_terms_enabled(ctx)) return false;
  for (const ConvTerm& t : terms)
    if (t.map || t.x_half || t.cin % 4 || uint64_t(t.cin) * cout * 4 > ctx.limits().max_storage_buffer_range)
      return false;
  return true;
}

// The fused terms (sparse_conv_terms.comp) in output runs whose y and x bindings fit the device limits.
void record_fused_terms(vk::Sequence& seq, std::span<const ConvTerm> terms, uint32_t n_out, uint32_t cout,
                        vk::Buffer* bias, const Epilogue& epilogue, vk::Buffer& y, const ConvLayout& l,
                        const LiveRows& live) {
  vk::Context& ctx = seq.context();
  uint32_t cin[4] = {0, 0, 0, 0}, widest = 0;
  for (size_t t = 0; t < terms.size(); ++t) widest = std::max(widest, cin[t] = terms[t].cin);
  const uint32_t code = epilogue_code(epilogue, bias != nullptr);
  vk::Kernel& k = ctx.kernel(shaders::sparse_conv_terms,
                             {l.wg_x, l.wg_y, uint32_t(terms.size()), cout, cin[0], cin[1], cin[2], cin[3], code,
                              vk::spec_float(epilogue.slope), l.rows, 0u, 0u, l.cols / 4, l.row_lanes ? 1u : 0u});
  const uint64_t most_rows = l.most_rows(ctx);
  struct Push {
    uint32_t n_out, row_base, live_index;
  };
  const vk::BufferRange unused(*terms[0].w);
  for (const vk::ElementRange& r : vk::row_ranges(ctx, n_out, {uint64_t(cout) * 4, uint64_t(widest) * 4}))
    for (uint64_t f = 0; f < r.count; f += most_rows) {
      const vk::ElementRange run{r.first + f, std::min(most_rows, r.count - f)};
      const uint32_t count = uint32_t(run.count);
      auto x = [&](size_t t) { return t < terms.size() ? vk::rows_of(*terms[t].x, run, cin[t] * 4) : unused; };
      auto w = [&](size_t t) { return t < terms.size() ? vk::BufferRange(*terms[t].w) : unused; };
      uint32_t gx, gy;
      l.groups(count, cout, gx, gy);
      seq.dispatch(k,
                   {x(0), x(1), x(2), x(3), w(0), w(1), w(2), w(3), bias ? vk::BufferRange(*bias) : unused,
                    vk::rows_of(y, run, cout * 4), live ? vk::BufferRange(*live.counts) : unused},
                   Push{count, uint32_t(run.first), live ? live.index : UINT32_MAX}, gx, gy, 1, "sparse conv");
    }
}

void check_term(const ConvTerm& t, uint32_t n_out, uint32_t cout, bool half) {
  const uint32_t K = t.map ? t.map->K : 1;
  if (t.map && t.map->n_out != n_out)
    throw Error("sparse_conv: kernel map has " + std::to_string(t.map->n_out) + " output rows, expected " +
                std::to_string(n_out));
  if (t.x_half && !half) throw Error("sparse_conv: a float16 input needs ConvStorage::half");
  if (t.w->size() < uint64_t(K) * t.cin * cout * bytes_of(half))
    throw Error("sparse_conv: weight buffer smaller than K x Cin x Cout");
  if (!t.map && t.x->size() < uint64_t(n_out) * t.cin * bytes_of(t.x_half))
    throw Error("sparse_conv: identity conv input smaller than its output rows");
}

void check_storage(vk::Context& ctx, const ConvStorage& st, uint32_t n_out, uint32_t cout, const vk::Buffer& y) {
  if (st.half && !ctx.info().storage_buffer_16bit)
    throw Error("sparse_conv: float16 storage needs storageBuffer16BitAccess, which " + ctx.info().name +
                " does not have");
  if (st.y_half && !st.half) throw Error("sparse_conv: a float16 output needs ConvStorage::half");
  if (y.size() < uint64_t(n_out) * cout * bytes_of(st.y_half)) throw Error("sparse_conv: output buffer too small");
  if (st.partial && st.partial->size() < uint64_t(n_out) * cout * 4)
    throw Error("sparse_conv: partial-sum buffer too small");
}
}  // namespace

void sparse_conv(vk::Sequence& seq, std::span<const ConvTerm> terms, uint32_t n_out, uint32_t cout,
                 const Epilogue& epilogue, vk::Buffer& y, const ConvVariant& variant, const ConvStorage& storage,
                 const LiveRows& live) {
  vk::Context& ctx = seq.context();
  if (terms.empty()) throw Error("sparse_conv needs at least one input");
  if (cout == 0 || cout % 8)
    throw Error("sparse_conv: output channels must be a multiple of 8, got " + std::to_string(cout));
  check_storage(ctx, storage, n_out, cout, y);
  if (epilogue.bias && epilogue.bias->size() < cout * 4u)
    throw Error("sparse_conv: bias shorter than the output channels");
  for (const ConvTerm& t : terms) check_term(t, n_out, cout, storage.half);
  if (n_out == 0) return;

  if (std::find(conv_variants().begin(), conv_variants().end(), variant) == conv_variants().end())
    throw Error("sparse_conv: no such variant " + variant.name());
  const ConvLayout layout = layout_of(variant, cout);
  vk::Buffer* bias = epilogue.bias;
  if (!bias && epilogue.act != core::Activation::None) {  // activation without bias: add zeros
    bias = &seq.scratch(cout * 4);
    seq.fill(*bias, 0);
  }
  if (fusable(ctx, terms, cout, storage)) {
    record_fused_terms(seq, terms, n_out, cout, bias, epilogue, y, layout, live);
    return;
  }
  for (size_t j = 0; j < terms.size(); ++j) {
    const ConvTerm& t = terms[j];
    // A gathered input larger than one binding is read in windows of rows, one accumulating pass each; in
    // the usual case there is one window and the summation order is that of the CPU reference.
    // (An identity conv binds x with each output run instead, so it has one window.)
    const std::vector<vk::ElementRange> windows =
        t.map ? vk::read_windows(ctx, *t.x, uint64_t(t.cin) * bytes_of(t.x_half))
              : std::vector<vk::ElementRange>{{0, n_out}};
    const std::vector<OffsetPass> offsets =
        offset_passes(ctx, t, cout, variant.ordered, layout.rows_per_group(), bytes_of(storage.half));
    for (size_t w = 0; w < windows.size(); ++w) {
      for (size_t o = 0; o < offsets.size(); ++o) {
        const bool first = j == 0 && w == 0 && o == 0;
        const bool last = j + 1 == terms.size() && w + 1 == windows.size() && o + 1 == offsets.size();
        const ConvPass pass{&t,
                            windows[w],
                            windows.size() == 1,
                            offsets[o].offsets,
                            offsets[o].whole_weights,
                            offsets[o].order,
                            offsets[o].group_first,
                            layout,
                            !first,
                            last ? epilogue_code(epilogue, bias != nullptr) : 0};
        record_pass(seq, pass, n_out, cout, bias, epilogue.slope, pass_target(storage, y, first, last), live);
      }
    }
  }
}

uint64_t conv_flops(const core::KernelMap& map, uint32_t cin, uint32_t cout) {
  const uint64_t pairs = std::count_if(map.table.begin(), map.table.end(), [](int32_t i) { return i >= 0; });
  return 2 * pairs * cin * cout;
}

}  // namespace flow4d::ops
