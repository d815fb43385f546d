#pragma once
// Sparse convolution on the device (shaders/sparse_conv.comp): gather through a dense kernel map, GEMM with
// W[k], fused bias + activation. CPU twin: ref::sparse_conv.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "host_ref/sparse_conv.h"
#include "ops/kernel_map.h"
#include "vk/buffer.h"
#include "vk/sequence.h"

namespace flow4d::ops {

// Output rows one invocation computes (ROWS in sparse_conv.comp): the tile within which an offset is
// skipped only when none of the rows reads through it.
inline constexpr uint32_t kConvRowsPerTile = 16;

struct ConvTerm {
  vk::Buffer* x = nullptr;               // n_in rows x cin floats
  uint32_t cin = 0;
  const DeviceKernelMap* map = nullptr;  // nullptr: identity (1x1x1x1), row o reads row o
  vk::Buffer* w = nullptr;               // [K][cin][cout] floats (float16 with ConvStorage::half)
  bool x_half = false;                   // x holds float16 (ConvStorage::half only)
};

// Float16 storage with float32 arithmetic (shaders/sparse_conv_f16.comp; the device needs
// storageBuffer16BitAccess): every term's weights are float16, each x and y float16 or float32. A conv
// computed in several passes (offset groups, terms, input windows) keeps its partial sums in `partial`
// (n_out x cout floats, reused conv after conv), so only the loads and the final store round.
struct ConvStorage {
  bool half = false;
  bool y_half = false;
  vk::Buffer* partial = nullptr;  // needed when y_half and the conv takes more than one pass
};

struct Epilogue {
  vk::Buffer* bias = nullptr;  // cout floats, or none
  ref::Activation act = ref::Activation::None;
  float slope = 0.01f;
};

// How the conv shader is run: output rows per invocation, invocations per workgroup, and whether it walks
// the map's row orders where the map has them (ops/conv_order.h). Every variant sums each output in the
// same order, so they differ in speed only: the result is bitwise the same (ConvVariantTest). The tuner
// (model/conv_tuning.h) picks one per conv shape by measuring them.
struct ConvVariant {
  uint32_t rows = kConvRowsPerTile;  // 8, 16 or 32
  uint32_t invocations = 32;         // 32, 64 or 128 per workgroup (8 x 4 for 64 channels: measured on lavapipe)
  bool ordered = true;
  std::string name() const;          // e.g. "r16w32o" (o: ordered, n: natural)
  bool operator==(const ConvVariant&) const = default;
};
// Every variant the tuner may choose, the default first.
const std::vector<ConvVariant>& conv_variants();
// The variant `name()` gave; throws on another string.
ConvVariant conv_variant_from_name(const std::string& name);

// y (n_out x cout) = act(bias + sum_j conv(x_j, W_j)), terms accumulated in order. cout must be a
// multiple of 8. Output rows are processed in ranges that respect the device's binding limit.
void sparse_conv(vk::Sequence& seq, std::span<const ConvTerm> terms, uint32_t n_out, uint32_t cout,
                 const Epilogue& epilogue, vk::Buffer& y, const ConvVariant& variant = {}, const ConvStorage& storage = {});

// Floating-point operations of a conv over real (input, output) pairs: 2 * pairs * cin * cout.
uint64_t conv_flops(const ref::KernelMap& map, uint32_t cin, uint32_t cout);

}  // namespace flow4d::ops
