// float16: the rounding submissions and half-precision weights use, its exact widening, and weights stored
// as float16 in safetensors loading back as the rounded values.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/half.h"
#include "io/safetensors.h"
#include "model/graph.h"
#include "tests/scratch_dir.h"

namespace flow4d {
namespace {

// Every one of the 65536 halves widens to a float that rounds back to it (NaNs stay NaN).
TEST(HalfTest, EveryHalfWidensExactlyAndRoundsBack) {
  for (uint32_t h = 0; h < 65536; ++h) {
    const float f = core::half_to_float(uint16_t(h));
    const bool nan = ((h >> 10) & 0x1f) == 0x1f && (h & 0x3ff);
    if (nan) {
      EXPECT_TRUE(std::isnan(f)) << h;
      continue;
    }
    EXPECT_EQ(core::half_bits(f), uint16_t(h)) << "half 0x" << std::hex << h;
  }
  EXPECT_EQ(core::half_to_float(0x3c00), 1.0f);
  EXPECT_EQ(core::half_to_float(0xc000), -2.0f);
  EXPECT_EQ(core::half_to_float(0x0001), std::ldexp(1.0f, -24));  // the smallest subnormal
  EXPECT_EQ(core::half_to_float(0x7bff), 65504.0f);
  EXPECT_TRUE(std::isinf(core::half_to_float(0x7c00)));
}

TEST(HalfTest, HalfSafetensorsLoadAsTheRoundedWeights) {
  test::ScratchDir dir("half_weights");
  const core::TensorMap w = model::random_flow4d_weights(3);
  io::write_safetensors(dir / "w16.safetensors", w, {{"k", "v"}}, true, true);
  io::write_safetensors(dir / "w32.safetensors", w, {}, true, false);
  const io::SafetensorsFile back = io::read_safetensors(dir / "w16.safetensors");
  EXPECT_EQ(back.metadata.at("k"), "v");
  EXPECT_TRUE(back.skipped.empty());
  ASSERT_EQ(back.tensors.size(), w.size());
  for (const auto& [key, t] : w) {
    const core::RawTensor& b = back.tensors.at(key);
    ASSERT_EQ(b.shape, t.shape) << key;
    for (size_t i = 0; i < t.data.size(); ++i)
      ASSERT_EQ(b.data[i], core::half_to_float(core::half_bits(t.data[i]))) << key << "[" << i << "]";
  }
  EXPECT_LT(std::filesystem::file_size(dir / "w16.safetensors"),
            std::filesystem::file_size(dir / "w32.safetensors") * 6 / 10);
}

}  // namespace
}  // namespace flow4d
