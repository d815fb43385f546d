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
#include "vk/context.h"
#include "vk/sequence.h"

namespace flow4d::ops {

// Output rows one invocation computes (ROWS in sparse_conv.comp): the tile within which an offset is
// skipped only when none of the rows reads through it.
inline constexpr uint32_t kConvRowsPerTile = 16;

struct ConvTerm {
  vk::Buffer* x = nullptr;  // n_in rows x cin floats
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
  core::Activation act = core::Activation::None;
  float slope = 0.01f;
};

// How the conv shader is run: output rows per invocation, invocations per workgroup, and whether it walks
// the map's row orders where the map has them (ops/conv_order.h). Every variant sums each output in the
// same order, so they differ in speed only: the result is bitwise the same (ConvVariantTest). The tuner
// (model/conv_tuning.h) picks one per conv shape by measuring them.
struct ConvVariant {
  uint32_t rows = kConvRowsPerTile;  // 8, 16 or 32 (4 too in the row-lanes layout)
  uint32_t invocations = 32;         // 32, 64 or 128 per workgroup (8 x 4 for 64 channels: measured on lavapipe)
  bool ordered = true;
  // 0: 8 output channels per invocation, the workgroup's x taking neighbouring channel blocks and y its
  // row groups. 16 or 32 ("row lanes"): that many channels per invocation (fewer where cout is not a multiple:
  // the largest power of two >= 8 dividing it), x taking the row groups and the workgroup's y its
  // channel block, so a workgroup reads one W address at a time and fills the SIMD lanes whatever cout.
  uint32_t cols = 0;
  std::string name() const;  // e.g. "r16w32o", "r8c32w64o" (o: ordered, n: natural)
  bool operator==(const ConvVariant&) const = default;
};
// Every variant the tuner may choose, the default first.
const std::vector<ConvVariant>& conv_variants();
// The variant a conv runs on this device until `flow4d tune` measures another: by device class. On a CPU
// device (lavapipe) r8c32w64o, which ran the AV2 sample's 4D network in 0.66 of the classic layout's time
// there (its SIMD lanes are along x, which the classic layout fills only at 64 or more channels; r16c32w64o
// is faster still but takes about three times as long to compile); on a GPU the classic ConvVariant{},
// whose 128 accumulators per invocation fit a GPU's registers where 256 may not.
// FLOW4D_CONV_VARIANT=NAME replaces it (to compare variants end to end; a tuning file still wins).
ConvVariant default_conv_variant(const vk::Context& ctx);
// Output rows that skip an offset together (the issued work --profile counts): an invocation's rows times
// the invocations of other rows in its subgroup of `subgroup` lanes, consecutive along x on every device:
// all of them for a row-lanes variant, subgroup / (channel blocks along x) for the classic layout.
uint32_t conv_skip_rows(const ConvVariant& v, uint32_t cout, uint32_t subgroup);
// The variant `name()` gave; throws on another string.
ConvVariant conv_variant_from_name(const std::string& name);

// y (n_out x cout) = act(bias + sum_j conv(x_j, W_j)), terms accumulated in order. cout must be a
// multiple of 8. Output rows are processed in ranges that respect the device's binding limit. With
// `live`, only the output rows before its count on the device are computed (the rest of a site set held
// at a guessed size: the maps' row orders must put them last, as order_rows does for a map with `live`).
void sparse_conv(vk::Sequence& seq, std::span<const ConvTerm> terms, uint32_t n_out, uint32_t cout,
                 const Epilogue& epilogue, vk::Buffer& y, const ConvVariant& variant = {},
                 const ConvStorage& storage = {}, const LiveRows& live = {});

// Floating-point operations of a conv over real (input, output) pairs: 2 * pairs * cin * cout.
uint64_t conv_flops(const core::KernelMap& map, uint32_t cin, uint32_t cout);

}  // namespace flow4d::ops
