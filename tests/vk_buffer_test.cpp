// Buffer round trips through both transfer paths (mapped and staged), at the sizes that break runtimes:
// nothing, one element, a million, and more than lavapipe's 128 MiB binding limit.
#include <gtest/gtest.h>

#include <algorithm>

#include <memory>
#include <numeric>
#include <vector>

#include "flow4d/error.h"
#include "tests/gpu_test.h"
#include "vk/buffer.h"
#include "vk/buffer_pool.h"
#include "vk/sequence.h"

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

TEST(BufferPoolTest, SizeClassesAreTightAndOrdered) {
  uint64_t prev = 0;
  for (uint64_t bytes = 0; bytes < (1ull << 34); bytes = bytes < 64 ? bytes + 1 : bytes + bytes / 7 + 3) {
    const uint64_t c = vk::BufferPool::size_class(bytes);
    ASSERT_GE(c, bytes);
    ASSERT_GE(c, 16u);
    ASSERT_EQ(c % 4, 0u) << "vkCmdFillBuffer needs multiples of 4";
    if (bytes > 4096) {
      ASSERT_LE(c, bytes + bytes / 8) << "at most 12.5% slack";
    }
    ASSERT_GE(c, prev) << "classes grow with the size";
    ASSERT_EQ(vk::BufferPool::size_class(c), c) << "a class is its own class";
    prev = c;
  }
}

// A freed buffer's memory serves the next buffer of its size class without a new device allocation; the
// pool gives memory back to the device when nobody took it between two trims.
TEST_F(BufferTest, FreedBuffersAreReusedAndTrimmed) {
  ctx().free_buffer_pool();
  const uint64_t base = ctx().memory_in_use(), allocs = ctx().allocations();
  VkBuffer first_handle;
  {
    vk::Buffer a(ctx(), 1 << 20);
    first_handle = a.handle();
    a.upload(std::vector<uint32_t>(1 << 18, 7u));
  }
  EXPECT_EQ(ctx().allocations(), allocs + 1);
  EXPECT_GE(ctx().pooled_bytes(), 1u << 20);
  EXPECT_GT(ctx().memory_in_use(), base) << "pooled memory is still device memory in use";
  {
    vk::Buffer b(ctx(), (1 << 20) - 100);  // same class
    EXPECT_EQ(b.handle(), first_handle);
    EXPECT_EQ(b.size(), (1u << 20) - 100) << "size() is what was asked for";
    EXPECT_EQ(ctx().allocations(), allocs + 1) << "reused, not allocated";
    if (ctx().poisons_buffers()) {
      EXPECT_EQ(b.download_as<uint32_t>(4), std::vector<uint32_t>(4, 0xFFFFFFFFu)) << "reused memory is poisoned again";
    }
    vk::Buffer c(ctx(), 3 << 20);  // another class
    EXPECT_EQ(ctx().allocations(), allocs + 2);
  }
  {
    vk::Buffer d(ctx(), (26 << 20) / 10);  // 2.6 MiB: a class below c's 3 MiB, near enough to take c's block
    EXPECT_EQ(ctx().allocations(), allocs + 2);
    vk::Buffer e(ctx(), 128 << 10);  // nothing held near 128 KiB: the 1 MiB block is too large to give
    EXPECT_EQ(ctx().allocations(), allocs + 3);
  }
  ctx().trim_buffer_pool();  // all were given back since the last trim: kept
  EXPECT_GE(ctx().pooled_bytes(), (4u << 20) + (128u << 10));
  ctx().trim_buffer_pool();  // not taken since: freed
  EXPECT_EQ(ctx().pooled_bytes(), 0u);
  EXPECT_EQ(ctx().memory_in_use(), base);
}

// The pool must not hide a buffer freed before the commands that use it ran: that is reported as an error
// and the memory is kept, so the commands still run on valid memory.
TEST(BufferPoolGuardTest, FreeingARecordedBufferIsAnError) {
  FLOW4D_REQUIRE_VULKAN();
  vk::Context ctx({.validation = true, .runtime = test::runtime()});
  vk::Sequence seq(ctx);
  auto early = std::make_unique<vk::Buffer>(ctx, 64);
  vk::Buffer kept(ctx, 64);
  seq.fill(*early, 1u);
  seq.fill(kept, 2u);
  early.reset();
  EXPECT_EQ(ctx.validation_errors(), 1u) << "freed while recorded";
  vk::Buffer next(ctx, 64);  // same size class: must not get the recorded buffer's memory
  seq.run();
  EXPECT_EQ(kept.download_as<uint32_t>(1)[0], 2u);
  {
    vk::Buffer after(ctx, 64);
    seq.fill(after, 3u);
    seq.run();
  }  // freed after its commands ran: fine
  EXPECT_EQ(ctx.validation_errors(), 1u);
}

// Discrete GPUs take the staging path; lavapipe maps memory. Force staging so both paths run here.
TEST(BufferStagingTest, RoundTripsThroughStaging) {
  FLOW4D_REQUIRE_VULKAN();
  vk::Context ctx({.validation = true, .force_staging = true, .poison_buffers = true, .runtime = test::runtime()});
  ASSERT_FALSE(ctx.maps_device_memory());
  {
    vk::Buffer probe(ctx, 4);
    EXPECT_FALSE(probe.mapped());
    EXPECT_EQ(probe.download_as<uint32_t>(1)[0], 0xFFFFFFFFu) << "poisoned by a fill where memory is not mapped";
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

// Sequence::upload puts host data into the submission in recording order: on a device that cannot map
// memory, several uploads into one buffer, around a copy that reads it, cost the run's one wait only.
TEST(BufferStagingTest, SequenceUploadsTravelInTheSubmission) {
  FLOW4D_REQUIRE_VULKAN();
  for (bool staging : {true, false}) {
    vk::Context ctx({.validation = true, .force_staging = staging, .runtime = test::runtime()});
    vk::Buffer dst(ctx, 64), snapshot(ctx, 64);
    const std::vector<uint32_t> first(16, 7u), second = {1, 2, 3, 4};
    vk::Sequence seq(ctx);
    const uint64_t waits = ctx.work().host_waits;
    seq.upload(dst, first.data(), 64);
    seq.copy(dst, snapshot, 64);             // reads the first upload
    seq.upload(dst, second.data(), 16, 16);  // after that copy, so staged even where memory is mapped
    EXPECT_EQ(ctx.work().host_waits, waits) << "recording waits for nothing";
    seq.run();
    EXPECT_EQ(ctx.work().host_waits, waits + 1) << (staging ? "staged" : "mapped");
    std::vector<uint32_t> want = first;
    std::copy(second.begin(), second.end(), want.begin() + 4);
    EXPECT_EQ(dst.download_as<uint32_t>(16), want);
    EXPECT_EQ(snapshot.download_as<uint32_t>(16), first) << "the copy saw the later upload";
    EXPECT_THROW(seq.upload(dst, first.data(), 64, 8), Error);
    EXPECT_EQ(ctx.validation_errors() + ctx.validation_warnings(), 0u);
  }
}

}  // namespace
}  // namespace flow4d
