#include "ops/hash_table.h"

#include <algorithm>
#include <bit>

#include "flow4d/error.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::ops {

uint32_t hash_capacity(uint32_t n) {
  if (n > (1u << 30)) throw Error("hash table: more than 2^30 keys");
  return std::bit_ceil(std::max<uint32_t>(2 * n, 16));
}

HashTable build_hash(vk::Sequence& seq, vk::Buffer& keys, uint32_t n) {
  vk::Context& ctx = seq.context();
  if (keys.size() < uint64_t(n) * 4) throw Error("hash table: key buffer holds fewer than n keys");
  HashTable t;
  t.capacity = hash_capacity(n);
  t.keys = std::make_unique<vk::Buffer>(ctx, uint64_t(t.capacity) * 4);
  t.rows = std::make_unique<vk::Buffer>(ctx, uint64_t(t.capacity) * 4);
  seq.fill(*t.keys, 0xFFFFFFFFu);
  seq.fill(*t.rows, 0xFFFFFFFFu);
  struct Push {
    uint32_t n, mask;
  };
  seq.dispatch_items(ctx.kernel(shaders::hash_insert), {keys, *t.keys, *t.rows}, Push{n, t.mask()}, n, "hash build");
  return t;
}

void query_hash(vk::Sequence& seq, const HashTable& table, vk::Buffer& queries, uint32_t n, vk::Buffer& rows) {
  struct Push {
    uint32_t n, mask;
  };
  seq.dispatch_items(seq.context().kernel(shaders::hash_query), {queries, *table.keys, *table.rows, rows},
                     Push{n, table.mask()}, n, "hash query");
}

}  // namespace flow4d::ops
