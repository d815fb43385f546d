// Scan, sort and tail fills, the GPU building blocks, against their CPU twins from empty to a few million items.
#include <gtest/gtest.h>

#include <algorithm>

#include <random>

#include "flow4d/error.h"
#include "host_ref/primitives.h"
#include "ops/scan.h"
#include "ops/sort.h"
#include "ops/tail_fill.h"
#include "tests/gpu_test.h"
#include "tests/sparse_util.h"

namespace flow4d {
namespace {

class PrimitivesTest : public test::GpuTest {};

TEST_F(PrimitivesTest, ExclusiveScanMatchesReference) {
  std::mt19937 rng(1);
  // From 4,097 values two levels of blocks (4,096 values a block on this device), from 2^24 + 1 three.
  for (uint32_t n : {0u, 1u, 2u, 1023u, 1024u, 1025u, 4096u, 4096u + 17u, 1u << 20, 3000001u, (1u << 24) + 4097u}) {
    std::vector<uint32_t> in(n);
    for (auto& v : in) v = rng() % 7;
    if (n > 5) in[n / 2] = 0xFFFFFFF0u;  // the total wraps modulo 2^32 on both sides
    std::vector<uint32_t> expect(n);
    const uint32_t expect_total = ref::exclusive_scan(in, expect);
    auto bin = test::upload_vector(ctx(), in);
    vk::Buffer out(ctx(), uint64_t(n) * 4), total(ctx(), 8);
    total.upload(std::vector<uint32_t>{123, 456});
    vk::Sequence seq(ctx());
    ops::exclusive_scan(seq, *bin, out, n, {total, 4, 4});
    seq.run();
    EXPECT_EQ(out.download_as<uint32_t>(n), expect) << "n = " << n;
    const auto t = total.download_as<uint32_t>(2);
    EXPECT_EQ(t[1], expect_total) << "n = " << n;
    EXPECT_EQ(t[0], 123u) << "the total must land at its offset only";
  }
}

std::vector<std::pair<uint32_t, uint32_t>> gpu_sort(vk::Context& ctx,
                                                    const std::vector<std::pair<uint32_t, uint32_t>>& in,
                                                    uint32_t max_invocations = 0, uint32_t key_bits = 32) {
  const uint32_t cap = ops::sort_capacity(uint32_t(in.size()));
  std::vector<uint32_t> flat(size_t(cap) * 2, 0xFFFFFFFFu);
  for (size_t i = 0; i < in.size(); ++i) flat[2 * i] = in[i].first, flat[2 * i + 1] = in[i].second;
  auto buf = test::upload_vector(ctx, flat);
  vk::Sequence seq(ctx);
  ops::sort_pairs(seq, *buf, uint32_t(in.size()), max_invocations, key_bits);
  seq.run();
  const auto back = buf->download_as<uint32_t>(size_t(cap) * 2);
  std::vector<std::pair<uint32_t, uint32_t>> out(in.size());
  for (size_t i = 0; i < in.size(); ++i) out[i] = {back[2 * i], back[2 * i + 1]};
  for (size_t i = in.size(); i < cap; ++i) EXPECT_EQ(back[2 * i], 0xFFFFFFFFu) << "padding must stay at the end";
  return out;
}

// The rows of a buffer past a count only the device holds (ops::fill_tail, ops::repeat_tail) against
// ref::fill_tail: counts below, at and above the size, from an empty buffer to 200,000 rows; exact.
TEST_F(PrimitivesTest, TailFillMatchesReference) {
  std::mt19937 rng(5);
  for (uint32_t size : {0u, 1u, 257u, 200000u}) {
    for (uint32_t count : {0u, size / 3, size, size + 5}) {
      for (bool repeat : {false, true}) {
        SCOPED_TRACE("size " + std::to_string(size) + ", count " + std::to_string(count) +
                     (repeat ? ", repeat" : ", value"));
        std::vector<uint32_t> v(size + 1);  // one entry past the size, which must not change
        for (uint32_t& x : v) x = rng();
        auto buf = std::make_unique<vk::Buffer>(ctx(), v.size() * 4);
        buf->upload(v.data(), v.size() * 4);
        const uint32_t counts[2] = {7, count};
        vk::Buffer count_buf(ctx(), 8);
        count_buf.upload(counts, 8);
        vk::Sequence seq(ctx());
        if (repeat)
          ops::repeat_tail(seq, count_buf, 1, *buf, size);
        else
          ops::fill_tail(seq, count_buf, 1, *buf, size, 0xFFFFFFFFu);
        seq.run();
        ref::fill_tail(std::span(v).first(size), count, size, 0xFFFFFFFFu, repeat);
        EXPECT_EQ(buf->download_as<uint32_t>(v.size()), v);
      }
    }
  }
  vk::Buffer small(ctx(), 16), counts(ctx(), 4);
  vk::Sequence seq(ctx());
  EXPECT_THROW(ops::fill_tail(seq, counts, 0, small, 5, 0), Error) << "a size past the buffer";
  EXPECT_THROW(ops::fill_tail(seq, counts, 1, small, 4, 0), Error) << "a count index past the counts";
}

TEST_F(PrimitivesTest, SortPairsMatchesReference) {
  std::mt19937 rng(2);
  for (uint32_t n : {0u, 1u, 5u, 1000u, 1024u, 1025u, 70000u, 600000u}) {
    for (int pattern = 0; pattern < 4; ++pattern) {
      std::vector<std::pair<uint32_t, uint32_t>> v(n);
      for (uint32_t i = 0; i < n; ++i) {
        const uint32_t key = pattern == 0   ? rng()       // random
                             : pattern == 1 ? rng() % 13  // many duplicates
                             : pattern == 2 ? i           // already sorted
                                            : n - i;      // reversed
        v[i] = {key, i};
      }
      if (n > 10) v[3].first = 0xFFFFFFFFu;  // a NO_KEY item, as dropped points have
      auto expect = v;
      ref::sort_pairs(expect);
      EXPECT_EQ(gpu_sort(ctx(), v), expect) << "n = " << n << " pattern " << pattern;
    }
  }
}

// Vulkan guarantees only 128 invocations per workgroup: the sort then works in smaller tiles.
TEST_F(PrimitivesTest, SortWithSmallWorkgroups) {
  std::mt19937 rng(3);
  for (uint32_t n : {1u, 300u, 5000u}) {
    std::vector<std::pair<uint32_t, uint32_t>> v(n);
    for (uint32_t i = 0; i < n; ++i) v[i] = {rng() % 97, i};
    auto expect = v;
    ref::sort_pairs(expect);
    EXPECT_EQ(gpu_sort(ctx(), v, 128), expect) << "n = " << n;
    EXPECT_EQ(gpu_sort(ctx(), v, 32), expect) << "n = " << n;
  }
}

// Equal keys keep their input order, whatever their values: the sort is stable, not a sort by value.
TEST_F(PrimitivesTest, SortIsStableByKey) {
  std::mt19937 rng(4);
  for (uint32_t n : {2u, 3000u, 50000u}) {
    std::vector<std::pair<uint32_t, uint32_t>> v(n);
    for (uint32_t i = 0; i < n; ++i) v[i] = {rng() % 5 == 0 ? 0xFFFFFFFFu : rng() % 50, rng()};
    auto expect = v;
    ref::sort_pairs(expect);
    EXPECT_EQ(gpu_sort(ctx(), v), expect) << "n = " << n;
  }
}

// Keys below 2^bits sort in ceil(bits / 4) passes; an odd count starts from a copy and still ends in place.
TEST_F(PrimitivesTest, SortByTheLowKeyBitsOnly) {
  std::mt19937 rng(5);
  for (uint32_t bits : {1u, 3u, 8u, 13u, 16u}) {
    for (uint32_t n : {2u, 1000u, 40000u}) {
      std::vector<std::pair<uint32_t, uint32_t>> v(n);
      for (uint32_t i = 0; i < n; ++i) v[i] = {rng() & ((1u << bits) - 1), i};
      auto expect = v;
      ref::sort_pairs(expect);
      EXPECT_EQ(gpu_sort(ctx(), v, 0, bits), expect) << bits << " bits, n = " << n;
    }
  }
  vk::Buffer b(ctx(), 8 * 16);
  vk::Sequence seq(ctx());
  EXPECT_THROW(ops::sort_pairs(seq, b, 16, 0, 0), Error);
  EXPECT_THROW(ops::sort_pairs(seq, b, 16, 0, 33), Error);
}

// A grid's keys sort in grid_key_bits(volume) bits with "no key" items among them, as voxelization and
// pooling sort them: the same order as the full 32-bit sort, also where the volume is a power of two.
TEST_F(PrimitivesTest, GridKeysSortInTheirOwnBits) {
  EXPECT_EQ(ops::grid_key_bits(1), 1u);
  EXPECT_EQ(ops::grid_key_bits(15), 4u);
  EXPECT_EQ(ops::grid_key_bits(16), 5u) << "key 15 must stay below the 'no key' pattern's low bits";
  EXPECT_EQ(ops::grid_key_bits(512ull * 512 * 32 * 5), 26u);
  EXPECT_THROW(ops::grid_key_bits(0xFFFFFFFFull), Error);
  std::mt19937 rng(6);
  for (uint64_t volume : {16ull, 1000ull, 1ull << 20, 41943040ull}) {
    std::vector<std::pair<uint32_t, uint32_t>> v(30000);
    for (uint32_t i = 0; i < v.size(); ++i) v[i] = {rng() % 7 == 0 ? 0xFFFFFFFFu : uint32_t(rng() % volume), i};
    auto expect = v;
    ref::sort_pairs(expect);
    EXPECT_EQ(gpu_sort(ctx(), v, 0, ops::grid_key_bits(volume)), expect) << "volume " << volume;
  }
}

TEST_F(PrimitivesTest, SortRefusesASmallBuffer) {
  vk::Buffer b(ctx(), 8 * 3000);
  vk::Sequence seq(ctx());
  EXPECT_THROW(ops::sort_pairs(seq, b, 3001), Error) << "buffer smaller than n pairs";
  EXPECT_EQ(ops::sort_capacity(0), 1024u);
  EXPECT_EQ(ops::sort_capacity(1025), 2048u);
}

}  // namespace
}  // namespace flow4d
