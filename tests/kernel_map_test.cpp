// Hash table, site sets and kernel maps: the CPU reference against brute force on tiny grids (the
// semantics of docs/model.md §4), and the GPU against the CPU, identical, from 0 sites to tens of
// thousands, uniform and LiDAR-like.
#include <algorithm>
#include <gtest/gtest.h>

#include <random>
#include <unordered_map>

#include "flow4d/error.h"
#include "host_ref/kernel_map.h"
#include "cpu/kernel_map.h"
#include "ops/hash_table.h"
#include "sparse/site_set.h"
#include "tests/gpu_test.h"
#include "tests/sparse_util.h"
#include "tests/thread_counts.h"

namespace flow4d {
namespace {

using core::Coord;
using core::Grid;
using core::KernelShape;

// Brute force: the input row whose coordinate equals `c`, by scanning every site.
int32_t find_site(const core::SiteSet& s, const Coord& c) {
  for (size_t i = 0; i < s.size(); ++i)
    if (s.coord(i) == c) return int32_t(i);
  return -1;
}

TEST(KernelMapRefTest, SubmanifoldMatchesBruteForce) {
  const Grid g{6, 5, 4, 3};
  const auto sites = core::site_set_from_coords(test::random_coords(g, 150, 1), g);
  for (const KernelShape k : {KernelShape{{3, 3, 3, 1}}, KernelShape{{1, 1, 1, 3}}, KernelShape{{1, 1, 1, 1}},
                              KernelShape{{3, 3, 3, 3}}, KernelShape{{3, 1, 3, 1}}}) {
    const auto m = ref::submanifold_map(sites, k);
    ASSERT_EQ(m.K, uint32_t(k.volume()));
    for (uint32_t o = 0; o < sites.size(); ++o) {
      const Coord c = sites.coord(o);
      uint32_t idx = 0;
      // Offsets row-major over (x, y, z, t), t fastest: k = ((rx * ky + ry) * kz + rz) * kt + rt.
      for (int rx = 0; rx < k.k[0]; ++rx)
        for (int ry = 0; ry < k.k[1]; ++ry)
          for (int rz = 0; rz < k.k[2]; ++rz)
            for (int rt = 0; rt < k.k[3]; ++rt, ++idx) {
              const Coord n{c.x + rx - k.k[0] / 2, c.y + ry - k.k[1] / 2, c.z + rz - k.k[2] / 2, c.t + rt - k.k[3] / 2};
              ASSERT_EQ(m.at(o, idx), find_site(sites, n)) << k.str() << " o=" << o << " k=" << idx;
            }
    }
  }
  // The centre offset of a submanifold map is the site itself: (3,3,3,1) -> k = 13, (1,1,1,3) -> k = 1.
  const auto m = ref::submanifold_map(sites, {{3, 3, 3, 1}});
  for (uint32_t o = 0; o < sites.size(); ++o) EXPECT_EQ(m.at(o, 13), int32_t(o));
  EXPECT_THROW(ref::submanifold_map(sites, {{2, 3, 3, 1}}), Error);
}

// The CPU executor's builder (a forward walk per offset over the sorted keys, blocks of sites over
// threads) gives the definition's table exactly, on one thread and on three: no site, one, random and
// surface sites, and sites at the grid's corners, where a neighbour's key computed past a face would alias
// a site on the far side.
TEST(KernelMapRefTest, FastSubmanifoldEqualsTheDefinition) {
  const Grid g{128, 128, 16, 5};
  std::vector<std::vector<Coord>> lists = {
      {}, {{0, 0, 0, 0}}, test::random_coords(g, 20000, 6), test::surface_coords(g, 30000, 7)};
  lists.push_back({{0, 0, 0, 0}, {127, 127, 15, 4}, {127, 0, 15, 0}, {126, 127, 15, 4}, {127, 127, 14, 3}});
  for (size_t l = 0; l < lists.size(); ++l) {
    const auto sites = core::site_set_from_coords(lists[l], g);
    for (const KernelShape k : {KernelShape{{3, 3, 3, 1}}, KernelShape{{1, 1, 1, 3}}, KernelShape{{1, 1, 1, 1}},
                                KernelShape{{3, 3, 3, 3}}, KernelShape{{3, 1, 3, 1}}}) {
      const auto def = ref::submanifold_map(sites, k);
      test::for_thread_counts({1, 3}, [&](int t) {
        const auto fast = cpu::submanifold_map_fast(sites, k);
        EXPECT_EQ(fast.n_out, def.n_out);
        EXPECT_EQ(fast.K, def.K);
        EXPECT_EQ(fast.table, def.table) << "list " << l << " kernel " << k.str() << ", " << t << " thread(s)";
      });
    }
  }
  EXPECT_THROW(cpu::submanifold_map_fast(core::SiteSet{g, {}}, {{2, 3, 3, 1}}), Error);
}

// The CPU executor's pooling equals the definition on one thread and on three: from no site to 30,000,
// odd grid sizes (sites whose parent lies beyond the output grid), strides of the network and a 3 x 1 x 3
// x 2 one, and a grid large enough that the fast path falls back to the definition.
TEST(KernelMapRefTest, FastDownsampleEqualsTheDefinition) {
  for (const Grid g : {Grid{128, 128, 16, 5}, Grid{9, 8, 5, 3}, Grid{4096, 4096, 64, 3}}) {
    const std::vector<std::vector<Coord>> lists = {{},
                                                   {{int(g.x) - 1, int(g.y) - 1, int(g.z) - 1, int(g.t) - 1}},
                                                   test::random_coords(g, std::min<size_t>(20000, g.volume() / 2), 14),
                                                   test::surface_coords(g, 30000, 15)};
    for (size_t l = 0; l < lists.size(); ++l) {
      const auto sites = core::site_set_from_coords(lists[l], g);
      for (const KernelShape s : {KernelShape{{2, 2, 2, 1}}, KernelShape{{2, 2, 1, 1}}, KernelShape{{3, 1, 3, 2}}}) {
        const std::string what = "grid " + std::to_string(g.x) + " list " + std::to_string(l) + " stride " + s.str();
        const auto def = ref::downsample(sites, s);
        test::for_thread_counts({1, 3}, [&](int t) {
          const auto fast = cpu::downsample_fast(sites, s);
          const std::string where = what + ", " + std::to_string(t) + " thread(s)";
          EXPECT_EQ(fast.out.grid, def.out.grid) << where;
          EXPECT_EQ(fast.out.keys, def.out.keys) << where;
          EXPECT_EQ(fast.parent, def.parent) << where;
          EXPECT_EQ(fast.offset, def.offset) << where;
          EXPECT_EQ(fast.map.n_out, def.map.n_out) << where;
          EXPECT_EQ(fast.map.table, def.map.table) << where;
        });
      }
    }
  }
}

TEST(KernelMapRefTest, DownsampleAndInverseMatchBruteForce) {
  const Grid g{9, 8, 5, 3};  // odd sizes: the last x and z planes lie beyond a (2,2,2,1) output grid
  const auto sites = core::site_set_from_coords(test::random_coords(g, 200, 2), g);
  for (const KernelShape s : {KernelShape{{2, 2, 2, 1}}, KernelShape{{2, 2, 1, 1}}}) {
    const auto d = ref::downsample(sites, s);
    EXPECT_EQ(d.out.grid, (Grid{(9 - 2) / 2 + 1, 4, s.k[2] == 2 ? 2u : 5u, 3}));
    // Output sites: every cell of the output grid that some input falls into, in key order.
    std::vector<uint32_t> expect_keys;
    for (uint32_t key = 0; key < d.out.grid.volume(); ++key) {
      const Coord o = core::coord_of(key, d.out.grid);
      bool any = false;
      for (size_t i = 0; i < sites.size(); ++i) {
        const Coord c = sites.coord(i);
        any |= c.x / s.k[0] == o.x && c.y / s.k[1] == o.y && c.z / s.k[2] == o.z && c.t / s.k[3] == o.t;
      }
      if (any) expect_keys.push_back(key);
    }
    EXPECT_EQ(d.out.keys, expect_keys);
    ASSERT_EQ(d.map.K, uint32_t(s.volume()));
    for (uint32_t o = 0; o < d.out.size(); ++o) {
      const Coord oc = d.out.coord(o);
      for (uint32_t k = 0; k < d.map.K; ++k) {
        // k = ((rx * sy + ry) * sz + rz) * st + rt reads input o * s + r.
        const Coord r = core::offset_of(int32_t(k), s);
        const Coord in{oc.x * s.k[0] + r.x, oc.y * s.k[1] + r.y, oc.z * s.k[2] + r.z, oc.t * s.k[3] + r.t};
        EXPECT_EQ(d.map.at(o, k), find_site(sites, in)) << s.str();
      }
    }
    const auto inv = ref::inverse_map(d);
    ASSERT_EQ(inv.n_out, sites.size());
    for (uint32_t i = 0; i < sites.size(); ++i) {
      const Coord c = sites.coord(i);
      const bool kept = d.out.grid.contains({c.x / s.k[0], c.y / s.k[1], c.z / s.k[2], c.t / s.k[3]});
      const int32_t r = ((c.x % s.k[0] * s.k[1] + c.y % s.k[1]) * s.k[2] + c.z % s.k[2]) * s.k[3] + c.t % s.k[3];
      for (uint32_t k = 0; k < inv.K; ++k) {
        const int32_t want = kept && int32_t(k) == r ? d.parent[i] : -1;
        EXPECT_EQ(inv.at(i, k), want);
      }
      if (kept) {
        EXPECT_EQ(d.map.at(d.parent[i], r), int32_t(i)) << "pooling and inverse are transposes";
      }
    }
  }
}

class SparseGpuTest : public test::GpuTest {
 protected:
  std::unique_ptr<sparse::SiteSet> upload_sites(const core::SiteSet& s) {
    auto keys = std::shared_ptr<vk::Buffer>(test::upload_vector(ctx(), s.keys));
    return std::make_unique<sparse::SiteSet>(s.grid, uint32_t(s.size()), keys);
  }
};

TEST_F(SparseGpuTest, HashTableMatchesAMap) {
  std::mt19937 rng(4);
  for (uint32_t n : {0u, 1u, 1000u, 200000u}) {
    std::vector<uint32_t> keys(n);
    for (auto& k : keys) k = rng() % (4 * n + 10);  // duplicates on purpose
    if (n > 2) keys[1] = 0xFFFFFFFFu;               // NO_KEY entries are skipped
    std::unordered_map<uint32_t, int32_t> expect;
    for (uint32_t i = 0; i < n; ++i)
      if (keys[i] != 0xFFFFFFFFu && !expect.count(keys[i])) expect[keys[i]] = int32_t(i);
    std::vector<uint32_t> queries;
    for (uint32_t i = 0; i < 2 * n + 5; ++i)
      queries.push_back(i % 3 == 0 && n ? keys[rng() % n] : rng() % (8 * n + 20));
    queries.push_back(0xFFFFFFFFu);
    auto kb = test::upload_vector(ctx(), keys);
    auto qb = test::upload_vector(ctx(), queries);
    vk::Buffer rows(ctx(), queries.size() * 4);
    vk::Sequence seq(ctx());
    const ops::HashTable table = ops::build_hash(seq, *kb, n);
    ops::query_hash(seq, table, *qb, uint32_t(queries.size()), rows);
    seq.run();
    EXPECT_GE(table.capacity, 2 * n);
    EXPECT_EQ(table.capacity & (table.capacity - 1), 0u);
    const auto got = rows.download_as<int32_t>(queries.size());
    for (size_t i = 0; i < queries.size(); ++i) {
      auto it = expect.find(queries[i]);
      ASSERT_EQ(got[i], it == expect.end() ? -1 : it->second) << "n = " << n << " query " << queries[i];
    }
  }
}

TEST_F(SparseGpuTest, SiteSetFromCoordsIsCanonical) {
  const Grid g{64, 64, 8, 5};
  auto coords = test::random_coords(g, 5000, 5);
  coords.insert(coords.end(), coords.begin(), coords.begin() + 100);  // duplicates collapse
  coords.push_back({63, 63, 7, 4});                                   // grid corners are inside
  coords.push_back({0, 0, 0, 0});
  vk::Sequence seq(ctx());
  const auto gpu = sparse::SiteSet::from_coords(seq, coords, g);
  const auto cpu = core::site_set_from_coords(coords, g);
  EXPECT_EQ(gpu->download_keys(), cpu.keys);
  EXPECT_EQ(sparse::SiteSet::from_coords(seq, std::vector<Coord>{}, g)->size(), 0u);

  coords.push_back({64, 0, 0, 0});
  coords.push_back({0, -1, 0, 0});
  try {
    sparse::SiteSet::from_coords(seq, coords, g);
    ADD_FAILURE() << "a coordinate outside the grid was accepted";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("2 site coordinate(s) outside the grid"), std::string::npos) << msg;
    EXPECT_NE(msg.find("(64, 0, 0, 0)"), std::string::npos) << msg;
  }
  EXPECT_THROW(core::site_set_from_coords(coords, g), Error);
}

void expect_map_eq(const ops::DeviceKernelMap& gpu, const core::KernelMap& cpu, const std::string& what) {
  ASSERT_EQ(gpu.n_out, cpu.n_out) << what;
  ASSERT_EQ(gpu.K, cpu.K) << what;
  EXPECT_EQ(gpu.table->download_as<int32_t>(cpu.table.size()), cpu.table) << what;
}

TEST_F(SparseGpuTest, SubmanifoldMapsMatchTheReference) {
  const Grid g{128, 128, 16, 5};
  std::vector<std::vector<Coord>> site_lists = {
      {}, {{0, 0, 0, 0}}, test::random_coords(g, 20000, 6), test::surface_coords(g, 20000, 7)};
  site_lists.push_back({{0, 0, 0, 0}, {127, 127, 15, 4}, {127, 0, 15, 0}, {126, 127, 15, 4}, {127, 127, 14, 3}});
  for (size_t l = 0; l < site_lists.size(); ++l) {
    const auto cpu_sites = core::site_set_from_coords(site_lists[l], g);
    auto gpu_sites = upload_sites(cpu_sites);
    vk::Sequence seq(ctx());
    for (const KernelShape k :
         {KernelShape{{3, 3, 3, 1}}, KernelShape{{1, 1, 1, 3}}, KernelShape{{1, 1, 1, 1}}, KernelShape{{3, 3, 3, 3}}}) {
      const auto& gm = gpu_sites->submanifold(seq, k);
      seq.run();
      expect_map_eq(gm, ref::submanifold_map(cpu_sites, k), "list " + std::to_string(l) + " kernel " + k.str());
    }
  }
}

// Maps whose table fits one binding are built from half the queries, each answer written twice
// (kmap_submanifold_mirror.comp); larger ones query every offset in ranges of rows. Both give the
// reference's table: here a device capped so that the tables exceed its binding limit.
TEST_F(SparseGpuTest, SubmanifoldMapsInRangesEqualTheMirroredOnes) {
  const Grid g{128, 128, 16, 5};
  const auto cpu_sites = core::site_set_from_coords(test::surface_coords(g, 20000, 7), g);
  vk::Context capped({.validation = true, .max_storage_buffer_range = 512 * 1024});
  sparse::SiteSet sites(g, uint32_t(cpu_sites.size()), test::upload_vector(capped, cpu_sites.keys));
  for (const KernelShape k : {KernelShape{{3, 3, 3, 1}}, KernelShape{{3, 3, 3, 3}}}) {
    ASSERT_GT(cpu_sites.size() * k.volume() * 4, 512u * 1024) << "the table must exceed the capped binding";
    vk::Sequence seq(capped);
    const auto& gm = sites.submanifold(seq, k);
    seq.run();
    expect_map_eq(gm, ref::submanifold_map(cpu_sites, k), "ranged, kernel " + k.str());
  }
  EXPECT_EQ(capped.validation_errors(), 0u);
}

TEST_F(SparseGpuTest, DownsampleAndInverseMatchTheReference) {
  const Grid g{128, 128, 16, 5};
  const std::vector<std::vector<Coord>> site_lists = {
      {}, {{127, 127, 15, 4}}, test::random_coords(g, 20000, 8), test::surface_coords(g, 30000, 9)};
  for (size_t l = 0; l < site_lists.size(); ++l) {
    const auto cpu_sites = core::site_set_from_coords(site_lists[l], g);
    auto gpu_sites = upload_sites(cpu_sites);
    for (const KernelShape s : {KernelShape{{2, 2, 2, 1}}, KernelShape{{2, 2, 1, 1}}}) {
      const std::string what = "list " + std::to_string(l) + " stride " + s.str();
      const auto cpu = ref::downsample(cpu_sites, s);
      vk::Sequence seq(ctx());
      const auto& gd = gpu_sites->downsample(seq, s);
      const auto& ginv = gpu_sites->inverse(seq, s);
      seq.run();
      EXPECT_EQ(gd.out_grid, cpu.out.grid) << what;
      ASSERT_EQ(gd.n_out, cpu.out.size()) << what;
      EXPECT_EQ(gpu_sites->coarser(seq, s).download_keys(), cpu.out.keys) << what;
      EXPECT_EQ(gd.parent->download_as<int32_t>(cpu.parent.size()), cpu.parent) << what;
      EXPECT_EQ(gd.offset->download_as<int32_t>(cpu.offset.size()), cpu.offset) << what;
      expect_map_eq(gd.map, cpu.map, what + " pooling map");
      expect_map_eq(ginv, ref::inverse_map(cpu), what + " inverse map");
    }
  }
}

// Both ways of finding a pooling's output sites give the definition's result, on a grid whose coarse
// bitmap is small (the automatic choice there: bitmap) and on one whose bitmap is large (hashed), from no
// site to 30,000.
TEST_F(SparseGpuTest, BothPoolingPathsGiveTheReference) {
  for (const Grid g : {Grid{128, 128, 16, 5}, Grid{2048, 2048, 64, 5}}) {
    const std::vector<std::vector<Coord>> site_lists = {{},
                                                        {{int(g.x) - 1, int(g.y) - 1, int(g.z) - 1, int(g.t) - 1}},
                                                        test::random_coords(g, 20000, 11),
                                                        test::surface_coords(g, 30000, 12)};
    for (size_t l = 0; l < site_lists.size(); ++l) {
      const auto cpu_sites = core::site_set_from_coords(site_lists[l], g);
      const uint32_t n = uint32_t(cpu_sites.size());
      vk::Buffer keys(ctx(), uint64_t(n) * 4);
      keys.upload(cpu_sites.keys.data(), uint64_t(n) * 4);
      for (const KernelShape s : {KernelShape{{2, 2, 2, 1}}, KernelShape{{2, 2, 1, 1}}}) {
        const auto cpu = ref::downsample(cpu_sites, s);
        for (const ops::PoolingPath path : {ops::PoolingPath::bitmap, ops::PoolingPath::hashed}) {
          const std::string what = "grid " + std::to_string(g.x) + " list " + std::to_string(l) + " stride " + s.str() +
                                   (path == ops::PoolingPath::bitmap ? " bitmap" : " hashed");
          vk::Sequence seq(ctx());
          const ops::DeviceDownsample d = ops::downsample(seq, keys, n, g, s, path);
          seq.run();
          ASSERT_EQ(d.n_out, cpu.out.size()) << what;
          EXPECT_EQ(d.out_keys->download_as<uint32_t>(d.n_out), cpu.out.keys) << what;
          EXPECT_EQ(d.parent->download_as<int32_t>(n), cpu.parent) << what;
          EXPECT_EQ(d.offset->download_as<int32_t>(n), cpu.offset) << what;
          expect_map_eq(d.map, cpu.map, what + " pooling map");
        }
      }
    }
  }
}

// Four poolings chained in one submission give, level by level, what the definition gives; on a grid
// whose first coarse bitmap would be too large the chain builds nothing and the levels are pooled one at
// a time, with the same result.
TEST_F(SparseGpuTest, PoolingChainEqualsTheReferenceLevelByLevel) {
  const std::vector<KernelShape> strides = {{{2, 2, 2, 1}}, {{2, 2, 2, 1}}, {{2, 2, 1, 1}}, {{2, 2, 2, 1}}};
  for (const Grid g : {Grid{256, 256, 32, 5}, Grid{2048, 2048, 64, 5}}) {
    const auto cpu_sites = core::site_set_from_coords(test::surface_coords(g, 30000, 13), g);
    const bool chained = g.x == 256;
    {  // the count on the device, the host given only a bound (as after ops::record_voxelize)
      vk::Sequence seq(ctx());
      auto probe = upload_sites(cpu_sites);
      const uint32_t n = probe->size();
      vk::Buffer count(ctx(), 4);
      count.upload(&n, 4);
      const auto chain = ops::downsample_chain(seq, probe->keys(), n + 1000, g, strides, &count);
      seq.run();
      ASSERT_EQ(chain.size(), chained ? 4u : 0u);
      if (chained) {
        EXPECT_EQ(chain.front().n_in, n);
        EXPECT_EQ(chain.front().n_out, ref::downsample(cpu_sites, strides[0]).out.size());
      }
    }
    auto gpu_sites = upload_sites(cpu_sites);
    vk::Sequence seq(ctx());
    gpu_sites->pool_chain(seq, strides);
    EXPECT_EQ(gpu_sites->builds(), chained ? 1 : 0) << "the chain builds the first pooling, or nothing";
    const core::SiteSet* cpu_level = &cpu_sites;
    sparse::SiteSet* gpu_level = gpu_sites.get();
    std::vector<ref::Downsample> cpu_downs;
    cpu_downs.reserve(strides.size());  // cpu_level points into it
    for (size_t l = 0; l < strides.size(); ++l) {
      const std::string what = "grid " + std::to_string(g.x) + " level " + std::to_string(l);
      cpu_downs.push_back(ref::downsample(*cpu_level, strides[l]));
      const ref::Downsample& cpu = cpu_downs.back();
      const ops::DeviceDownsample& d = gpu_level->downsample(seq, strides[l]);
      seq.run();
      ASSERT_EQ(d.n_in, cpu_level->size()) << what;
      ASSERT_EQ(d.n_out, cpu.out.size()) << what;
      EXPECT_EQ(d.out_keys->download_as<uint32_t>(d.n_out), cpu.out.keys) << what;
      EXPECT_EQ(d.parent->download_as<int32_t>(d.n_in), cpu.parent) << what;
      EXPECT_EQ(d.offset->download_as<int32_t>(d.n_in), cpu.offset) << what;
      expect_map_eq(d.map, cpu.map, what + " pooling map");
      gpu_level = &gpu_level->coarser(seq, strides[l]);
      cpu_level = &cpu_downs.back().out;
    }
  }
}

// The chain at guessed sizes (the network's path), whose rank pass writes each pooling map: with room to
// spare every level's map is the reference's, its padding rows empty; with a first guess too small, the
// rows it holds are still the reference's (the sites of the rows it drops have no entry). Exact.
TEST_F(SparseGpuTest, SizedChainMapsAreTheReferenceAtTheirSizes) {
  const Grid g{256, 256, 32, 5};
  const std::vector<KernelShape> strides = {{{2, 2, 2, 1}}, {{2, 2, 1, 1}}};
  const auto cpu_sites = core::site_set_from_coords(test::surface_coords(g, 30000, 17), g);
  const ref::Downsample first = ref::downsample(cpu_sites, strides[0]);
  const ref::Downsample second = ref::downsample(first.out, strides[1]);
  const uint32_t n = uint32_t(cpu_sites.size()), n1 = uint32_t(first.out.size()), n2 = uint32_t(second.out.size());
  for (const bool roomy : {true, false}) {
    auto probe = upload_sites(cpu_sites);
    vk::Buffer count(ctx(), 4);
    count.upload(&n, 4);
    vk::Sequence seq(ctx());
    const std::vector<uint32_t> sizes = {n + 7, roomy ? n1 + 100 : n1 / 2, n2 + 3};
    const ops::SizedChain chain = ops::downsample_chain_sized(seq, probe->keys(), n + 7, g, strides, count, sizes);
    seq.run();
    ASSERT_EQ(chain.levels.size(), 2u);
    const std::string what = roomy ? "roomy" : "first level too small";
    const ops::DeviceKernelMap& m1 = chain.levels[0].map;
    ASSERT_EQ(m1.n_out, sizes[1]) << what;
    const auto t1 = m1.table->download_as<int32_t>(size_t(m1.n_out) * m1.K);
    const size_t live1 = std::min<size_t>(n1, m1.n_out) * m1.K;
    EXPECT_EQ(std::vector<int32_t>(t1.begin(), t1.begin() + live1),
              std::vector<int32_t>(first.map.table.begin(), first.map.table.begin() + live1))
        << what;
    EXPECT_TRUE(std::all_of(t1.begin() + live1, t1.end(), [](int32_t v) { return v == -1; }))
        << what << ": padding rows";
    if (!roomy) continue;  // past a level that dropped rows the chain is not valid
    const ops::DeviceKernelMap& m2 = chain.levels[1].map;
    const auto t2 = m2.table->download_as<int32_t>(size_t(m2.n_out) * m2.K);
    EXPECT_EQ(std::vector<int32_t>(t2.begin(), t2.begin() + second.map.table.size()), second.map.table);
    EXPECT_TRUE(std::all_of(t2.begin() + second.map.table.size(), t2.end(), [](int32_t v) { return v == -1; }));
  }
}

TEST_F(SparseGpuTest, MapsAreBuiltOncePerSiteSet) {
  const Grid g{64, 64, 8, 5};
  const auto cpu_sites = core::site_set_from_coords(test::random_coords(g, 3000, 10), g);
  auto s = upload_sites(cpu_sites);
  vk::Sequence seq(ctx());
  const auto* a = &s->submanifold(seq, {{3, 3, 3, 1}});
  const auto* b = &s->submanifold(seq, {{1, 1, 1, 3}});
  EXPECT_EQ(s->builds(), 3);  // the hash table and two maps
  EXPECT_EQ(&s->submanifold(seq, {{3, 3, 3, 1}}), a);
  EXPECT_EQ(&s->submanifold(seq, {{1, 1, 1, 3}}), b);
  const auto* pool = &s->downsample(seq, {{2, 2, 2, 1}});
  const auto* inv = &s->inverse(seq, {{2, 2, 2, 1}});  // served by the same pooling
  EXPECT_EQ(&s->downsample(seq, {{2, 2, 2, 1}}), pool);
  EXPECT_EQ(&s->inverse(seq, {{2, 2, 2, 1}}), inv);
  EXPECT_EQ(s->builds(), 5);
  seq.run();
  EXPECT_THROW(s->submanifold(seq, {{2, 2, 2, 1}}), Error);
}

}  // namespace
}  // namespace flow4d
