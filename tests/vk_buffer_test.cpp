// Buffer round trips through both transfer paths (mapped and staged), at the sizes that break runtimes:
// nothing, one element, a million, and more than lavapipe's 128 MiB binding limit.
#include <gtest/gtest.h>

#include <numeric>
#include <vector>

#include "flow4d/error.h"
#include "tests/gpu_test.h"
#include "vk/buffer.h"

namespace flow4d {
namespace {

std::vector<float> ramp(size_t n) {
  std::vector<float> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = float(i) * 0.5f - 7.0f;
  return v;
}

void round_trip(vk::Context& ctx, size_t n) {
  const auto src = ramp(n);
  vk::Buffer b(ctx, n * sizeof(float));
  EXPECT_EQ(b.size(), n * sizeof(float));
  b.upload(src);
  const auto back = b.download_as<float>(n);
  ASSERT_EQ(back.size(), n);
  EXPECT_TRUE(std::equal(src.begin(), src.end(), back.begin())) << "round trip of " << n << " floats changed data";
}

class BufferTest : public test::GpuTest {};

TEST_F(BufferTest, RoundTripsEmptyOneAndMillion) {
  for (size_t n : {size_t(0), size_t(1), size_t(1) << 20}) round_trip(ctx(), n);
}

TEST_F(BufferTest, RoundTripAbove128MiB) {
  const size_t n = (160ull << 20) / sizeof(float);  // 160 MiB: above lavapipe's binding limit
  round_trip(ctx(), n);
}

TEST_F(BufferTest, PartialTransfersAtOffsets) {
  vk::Buffer b(ctx(), 64 * sizeof(uint32_t));
  std::vector<uint32_t> zeros(64, 0), part = {7, 8, 9};
  b.upload(zeros);
  b.upload(part, 10 * sizeof(uint32_t));
  const auto all = b.download_as<uint32_t>(64);
  for (size_t i = 0; i < 64; ++i) EXPECT_EQ(all[i], (i >= 10 && i < 13) ? part[i - 10] : 0u) << i;
  EXPECT_EQ(b.download_as<uint32_t>(2, 11 * sizeof(uint32_t)), (std::vector<uint32_t>{8, 9}));
}

TEST_F(BufferTest, TransfersPastTheEndAreRefused) {
  vk::Buffer b(ctx(), 16);
  std::vector<uint8_t> big(17);
  EXPECT_THROW(b.upload(big.data(), big.size()), Error);
  EXPECT_THROW(b.download(big.data(), 8, 12), Error);
  EXPECT_THROW(b.download(big.data(), 1, ~0ull), Error);  // offset overflow must not wrap
}

// Discrete GPUs take the staging path; lavapipe maps memory. Force staging so both paths run here.
TEST(BufferStagingTest, RoundTripsThroughStaging) {
  FLOW4D_REQUIRE_VULKAN();
  vk::Context ctx({.validation = true, .force_staging = true});
  ASSERT_FALSE(ctx.maps_device_memory());
  {
    vk::Buffer probe(ctx, 4);
    EXPECT_FALSE(probe.mapped());
  }
  // 0, 1, and 40 MiB + 3 floats: more than one 32 MiB staging chunk with a ragged tail.
  for (size_t n : {size_t(0), size_t(1), size_t((40ull << 20) / 4 + 3)}) round_trip(ctx, n);
  vk::Buffer b(ctx, 32);
  const std::vector<uint32_t> part = {1, 2};
  b.upload(part, 8);
  EXPECT_EQ(b.download_as<uint32_t>(2, 8), part);
  EXPECT_EQ(ctx.validation_errors(), 0u);
  EXPECT_EQ(ctx.validation_warnings(), 0u);
}

}  // namespace
}  // namespace flow4d
