#include "sparse/site_set.h"

#include "flow4d/error.h"
#include "ops/conv_order.h"
#include "ops/sort.h"
#include "ops/unique_runs.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::sparse {

SiteSet::SiteSet(core::Grid grid, uint32_t count, std::shared_ptr<vk::Buffer> keys)
    : grid_(grid), count_(count), keys_(std::move(keys)) {
  core::check_grid(grid_);
  if (keys_->size() < uint64_t(count_) * 4) throw Error("SiteSet: key buffer smaller than the site count");
}

std::unique_ptr<SiteSet> SiteSet::from_coords(vk::Sequence& seq, std::span<const core::Coord> coords,
                                              const core::Grid& grid) {
  core::check_grid(grid);
  vk::Context& ctx = seq.context();
  if (coords.size() >= (1u << 31)) throw Error("SiteSet: more than 2^31 coordinates");
  const uint32_t n = uint32_t(coords.size());
  const uint32_t capacity = ops::sort_capacity(n);
  vk::Buffer& coord_buf = seq.scratch(uint64_t(n) * 16);
  vk::Buffer& pairs = seq.scratch(uint64_t(capacity) * 8);
  vk::Buffer status(ctx, 8), count(ctx, 4);  // read after run(), so not scratch
  vk::Buffer& starts = seq.scratch(uint64_t(n + 1) * 4);
  vk::Buffer& rows = seq.scratch(uint64_t(n) * 4);
  auto keys = std::make_shared<vk::Buffer>(ctx, uint64_t(n) * 4);
  coord_buf.upload(coords.data(), coords.size_bytes());
  const uint32_t status_init[2] = {0, 0xFFFFFFFFu};
  status.upload(status_init, 8);
  seq.fill(pairs, 0xFFFFFFFFu);
  struct Push {
    uint32_t grid[4];
    uint32_t n;
  };
  seq.dispatch_items(ctx.kernel(shaders::coords_to_keys), {coord_buf, pairs, status},
                     Push{{grid.x, grid.y, grid.z, grid.t}, n}, n, "site keys");
  ops::sort_pairs(seq, pairs, n, 0, ops::grid_key_bits(grid.volume()));
  ops::unique_runs(seq, pairs, n, {keys.get(), &starts, &rows, count});
  seq.run();
  uint32_t bad[2], sites = 0;
  status.download(bad, 8);
  if (bad[0] > 0) {
    const core::Coord& c = coords[bad[1]];
    throw Error(std::to_string(bad[0]) + " site coordinate(s) outside the grid " + std::to_string(grid.x) + " x " +
                std::to_string(grid.y) + " x " + std::to_string(grid.z) + " x " + std::to_string(grid.t) +
                ", the first at index " + std::to_string(bad[1]) + ": (" + std::to_string(c.x) + ", " +
                std::to_string(c.y) + ", " + std::to_string(c.z) + ", " + std::to_string(c.t) + ")");
  }
  count.download(&sites, 4);
  return std::make_unique<SiteSet>(grid, sites, std::move(keys));
}

std::vector<uint32_t> SiteSet::download_keys() const { return keys_->download_as<uint32_t>(count_); }

const ops::HashTable& SiteSet::hash(vk::Sequence& seq) {
  if (!hash_) {
    hash_ = std::make_unique<ops::HashTable>(ops::build_hash(seq, *keys_, count_));
    ++builds_;
  }
  return *hash_;
}

const ops::DeviceKernelMap& SiteSet::submanifold(vk::Sequence& seq, const core::KernelShape& kernel) {
  auto it = submanifold_.find(key(kernel));
  if (it == submanifold_.end()) {
    const ops::HashTable& h = hash(seq);
    it = submanifold_.emplace(key(kernel), ops::submanifold_map(seq, *keys_, count_, grid_, h, kernel)).first;
    it->second.live = live_;
    ops::order_rows(seq, it->second);
    ++builds_;
  }
  return it->second;
}

SiteSet& SiteSet::add_pooling(vk::Sequence& seq, ops::DeviceDownsample down, ops::LiveRows coarse_live) {
  Pooling p;
  p.down = std::move(down);
  p.down.map.live = coarse_live;
  ops::order_rows(seq, p.down.map);
  p.coarse = std::make_unique<SiteSet>(p.down.out_grid, p.down.n_out, p.down.out_keys);
  p.coarse->set_live(std::move(coarse_live));
  ++builds_;
  const auto stride = key(p.down.stride);
  return *pooling_.emplace(stride, std::move(p)).first->second.coarse;
}

const ops::DeviceDownsample& SiteSet::downsample(vk::Sequence& seq, const core::KernelShape& stride) {
  if (!pooling_.count(key(stride))) add_pooling(seq, ops::downsample(seq, *keys_, count_, grid_, stride));
  return pooling_.at(key(stride)).down;
}

void SiteSet::pool_chain(vk::Sequence& seq, const std::vector<core::KernelShape>& strides) {
  if (strides.empty() || pooling_.count(key(strides.front()))) return;
  add_chain(seq, ops::downsample_chain(seq, *keys_, count_, grid_, strides));
}

void SiteSet::add_chain(vk::Sequence& seq, std::vector<ops::DeviceDownsample> chain,
                        std::shared_ptr<vk::Buffer> live_counts) {
  if (!chain.empty() && chain.front().n_in != count_) throw Error("SiteSet: a pooling chain of another site set");
  if (live_counts) live_ = {live_counts, 0};
  SiteSet* level = this;
  for (size_t l = 0; l < chain.size(); ++l) {
    const ops::LiveRows coarse = live_counts ? ops::LiveRows{live_counts, uint32_t(l + 1)} : ops::LiveRows{};
    level = &level->add_pooling(seq, std::move(chain[l]), coarse);
  }
}

SiteSet& SiteSet::coarser(vk::Sequence& seq, const core::KernelShape& stride) {
  downsample(seq, stride);
  return *pooling_.at(key(stride)).coarse;
}

const ops::DeviceKernelMap& SiteSet::inverse(vk::Sequence& seq, const core::KernelShape& stride) {
  downsample(seq, stride);
  Pooling& p = pooling_.at(key(stride));
  if (!p.inverse) {
    p.inverse = std::make_unique<ops::DeviceKernelMap>(ops::inverse_map(seq, p.down));
    p.inverse->live = live_;
    ops::order_rows(seq, *p.inverse);
    ++builds_;
  }
  return *p.inverse;
}

}  // namespace flow4d::sparse
