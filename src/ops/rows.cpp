#include "ops/rows.h"

#include <algorithm>
#include <vector>

#include "flow4d/error.h"
#include "core/half.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

void linear_rows(vk::Sequence& seq, vk::Buffer& x, uint32_t n, uint32_t cin, vk::Buffer& w, uint32_t cout,
                 const Epilogue& epilogue, vk::Buffer& y) {
  if (x.size() < uint64_t(n) * cin * 4 || y.size() < uint64_t(n) * cout * 4 || w.size() < uint64_t(cin) * cout * 4)
    throw Error("linear_rows: a buffer is smaller than its shape");
  const uint32_t code = epilogue.act == core::Activation::ReLU        ? 2
                        : epilogue.act == core::Activation::LeakyReLU ? 3
                        : epilogue.bias                               ? 1
                                                                      : 0;
  vk::Buffer* bias = epilogue.bias;
  if (!bias) {
    bias = &seq.scratch(cout * 4);
    seq.fill(*bias, 0);
  }
  struct Push {
    uint32_t n;
  };
  vk::Kernel& k = seq.context().kernel(shaders::rows_linear, {cin, cout, code, vk::spec_float(epilogue.slope)});
  for (const vk::ElementRange& r : vk::row_ranges(seq.context(), n, {cin * 4u, cout * 4u}))
    seq.dispatch_items(k, {vk::rows_of(x, r, cin * 4u), w, *bias, vk::rows_of(y, r, cout * 4u)},
                       Push{uint32_t(r.count)}, r.count * cout, "linear");
}

void gather_rows(vk::Sequence& seq, vk::Buffer& x, uint32_t channels, vk::Buffer& index, uint32_t n, vk::Buffer& y) {
  if (index.size() < uint64_t(n) * 4 || y.size() < uint64_t(n) * channels * 4)
    throw Error("gather_rows: buffer too small");
  struct Push {
    uint32_t n, channels, in_first, in_count, first_pass;
  };
  vk::Context& ctx = seq.context();
  vk::Kernel& k = ctx.kernel(shaders::rows_gather);
  const uint64_t row_bytes = uint64_t(channels) * 4;
  const std::vector<vk::ElementRange> windows = vk::read_windows(ctx, x, row_bytes);  // of x, usually one
  for (size_t w = 0; w < windows.size(); ++w) {
    const vk::BufferRange xw = windows.size() == 1 ? vk::BufferRange(x) : vk::rows_of(x, windows[w], row_bytes);
    for (const vk::ElementRange& r : vk::row_ranges(ctx, n, {4u, row_bytes}))
      seq.dispatch_items(k, {xw, vk::rows_of(index, r, 4), vk::rows_of(y, r, row_bytes)},
                         Push{uint32_t(r.count), channels, uint32_t(windows[w].first),
                              uint32_t(std::min<uint64_t>(windows[w].count, UINT32_MAX)), w == 0 ? 1u : 0u},
                         r.count * channels, "gather");
  }
}

void concat_rows(vk::Sequence& seq, vk::Buffer& a, uint32_t ca, vk::Buffer& b, uint32_t cb, uint32_t n, vk::Buffer& y) {
  if (a.size() < uint64_t(n) * ca * 4 || b.size() < uint64_t(n) * cb * 4 || y.size() < uint64_t(n) * (ca + cb) * 4)
    throw Error("concat_rows: buffer too small");
  struct Push {
    uint32_t n, ca, cb;
  };
  vk::Kernel& k = seq.context().kernel(shaders::rows_concat);
  for (const vk::ElementRange& r : vk::row_ranges(seq.context(), n, {ca * 4u, cb * 4u, (ca + cb) * 4u}))
    seq.dispatch_items(k, {vk::rows_of(a, r, ca * 4u), vk::rows_of(b, r, cb * 4u), vk::rows_of(y, r, (ca + cb) * 4u)},
                       Push{uint32_t(r.count), ca, cb}, r.count * (ca + cb), "concat");
}

std::unique_ptr<vk::Buffer> upload_rows(vk::Context& ctx, const core::RowMatrix& m) {
  auto b = std::make_unique<vk::Buffer>(ctx, uint64_t(m.size()) * 4);
  b->upload(m.data(), uint64_t(m.size()) * 4);
  return b;
}

core::RowMatrix download_rows(const vk::Buffer& b, size_t rows, size_t cols) {
  core::RowMatrix m(rows, cols);
  b.download(m.data(), uint64_t(rows) * cols * 4);
  return m;
}

std::unique_ptr<vk::Buffer> upload_rows_half(vk::Context& ctx, const core::RowMatrix& m) {
  std::vector<uint16_t> h(size_t(m.size()));
  for (size_t i = 0; i < h.size(); ++i) h[i] = core::half_bits(m.data()[i]);
  auto b = std::make_unique<vk::Buffer>(ctx, uint64_t(h.size()) * 2);
  b->upload(h.data(), uint64_t(h.size()) * 2);
  return b;
}

core::RowMatrix download_rows_half(const vk::Buffer& b, size_t rows, size_t cols) {
  std::vector<uint16_t> h(rows * cols);
  b.download(h.data(), uint64_t(h.size()) * 2);
  core::RowMatrix m(rows, cols);
  for (size_t i = 0; i < h.size(); ++i) m.data()[i] = core::half_to_float(h[i]);
  return m;
}

}  // namespace flow4d::ops
