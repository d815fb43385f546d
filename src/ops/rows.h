#pragma once
// Row ops for the VFE and the point head (shaders/rows_*.comp). CPU twins in host_ref/sparse_conv.h.
#include <cstdint>
#include <memory>

#include "host_ref/sparse_conv.h"
#include "ops/sparse_conv.h"
#include "vk/buffer.h"
#include "vk/sequence.h"

namespace flow4d::ops {

// y (n x cout) = act(x (n x cin) . W (cin x cout) + bias).
void linear_rows(vk::Sequence& seq, vk::Buffer& x, uint32_t n, uint32_t cin, vk::Buffer& w, uint32_t cout,
                 const Epilogue& epilogue, vk::Buffer& y);
// y[i] = x[index[i]] (channels floats per row), zeros where index[i] < 0.
void gather_rows(vk::Sequence& seq, vk::Buffer& x, uint32_t channels, vk::Buffer& index, uint32_t n, vk::Buffer& y);
// y = [a | b] for n rows.
void concat_rows(vk::Sequence& seq, vk::Buffer& a, uint32_t ca, vk::Buffer& b, uint32_t cb, uint32_t n, vk::Buffer& y);

// Row matrices to and from the device (synchronous: outside a Sequence's recording).
std::unique_ptr<vk::Buffer> upload_rows(vk::Context& ctx, const core::RowMatrix& m);
core::RowMatrix download_rows(const vk::Buffer& b, size_t rows, size_t cols);
// The same in float16 storage (core/half.h's rounding; read back exactly).
std::unique_ptr<vk::Buffer> upload_rows_half(vk::Context& ctx, const core::RowMatrix& m);
core::RowMatrix download_rows_half(const vk::Buffer& b, size_t rows, size_t cols);

}  // namespace flow4d::ops
