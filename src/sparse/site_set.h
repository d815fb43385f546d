#pragma once
// A site set on the device with everything derived from it built once and cached (docs/principles.md principle 4):
// its hash table, its submanifold maps per kernel, and per pooling stride the coarser site set, the
// pooling map and the inverse conv's map. Nobody passes cache keys by hand.
#include <map>
#include <memory>
#include <span>
#include <vector>

#include "core/sparse.h"
#include "ops/hash_table.h"
#include "ops/kernel_map.h"
#include "vk/sequence.h"

namespace flow4d::sparse {

class SiteSet {
 public:
  // `keys` holds `count` canonical keys (sorted, unique) of `grid`.
  SiteSet(core::Grid grid, uint32_t count, std::shared_ptr<vk::Buffer> keys);
  // Sorts and de-duplicates coordinates on the device; a coordinate outside the grid is an error that
  // names it. Runs `seq`.
  static std::unique_ptr<SiteSet> from_coords(vk::Sequence& seq, std::span<const core::Coord> coords,
                                              const core::Grid& grid);

  const core::Grid& grid() const { return grid_; }
  uint32_t size() const { return count_; }
  // Held at a guessed size: the rows that are real (ops::LiveRows); every map built from here on for
  // output rows of this set carries it, so their row orders put the padding last.
  const ops::LiveRows& live() const { return live_; }
  void set_live(ops::LiveRows live) { live_ = std::move(live); }
  vk::Buffer& keys() const { return *keys_; }
  std::vector<uint32_t> download_keys() const;

  // Each records its build into `seq` the first time it is asked for; coarser() runs `seq`.
  const ops::HashTable& hash(vk::Sequence& seq);
  const ops::DeviceKernelMap& submanifold(vk::Sequence& seq, const core::KernelShape& kernel);
  const ops::DeviceDownsample& downsample(vk::Sequence& seq, const core::KernelShape& stride);
  SiteSet& coarser(vk::Sequence& seq, const core::KernelShape& stride);
  // Pools this set by strides[0], that result by strides[1], ... ahead of time (ops::downsample_chain: one
  // host wait for all of them, where coarser() level by level waits once each); later coarser() and
  // downsample() calls find them built. Runs `seq`.
  void pool_chain(vk::Sequence& seq, const std::vector<core::KernelShape>& strides);
  // Takes poolings built elsewhere (ops::downsample_chain of this set's keys) as this set's, its coarser
  // set's, and so on. With `live_counts` (ops::SizedChain::counts) the sets are at guessed sizes: this one
  // lives to live_counts[0], its coarser set to [1], ...
  void add_chain(vk::Sequence& seq, std::vector<ops::DeviceDownsample> chain,
                 std::shared_ptr<vk::Buffer> live_counts = nullptr);
  const ops::DeviceKernelMap& inverse(vk::Sequence& seq, const core::KernelShape& stride);

  // How many maps were built (not served from the cache): for tests and the profile.
  int builds() const { return builds_; }

 private:
  struct Pooling {
    ops::DeviceDownsample down;
    std::unique_ptr<SiteSet> coarse;
    std::unique_ptr<ops::DeviceKernelMap> inverse;
  };
  static std::array<int32_t, 4> key(const core::KernelShape& s) { return s.k; }
  SiteSet& add_pooling(vk::Sequence& seq, ops::DeviceDownsample down, ops::LiveRows coarse_live = {});

  core::Grid grid_;
  uint32_t count_ = 0;
  std::shared_ptr<vk::Buffer> keys_;
  ops::LiveRows live_;
  std::unique_ptr<ops::HashTable> hash_;
  std::map<std::array<int32_t, 4>, ops::DeviceKernelMap> submanifold_;
  std::map<std::array<int32_t, 4>, Pooling> pooling_;
  int builds_ = 0;
};

}  // namespace flow4d::sparse
