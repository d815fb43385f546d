// The four block types of the paper's ablation (docs/model.md §3, "Block types"), written in the graph's
// vocabulary. Every conv is followed by its BatchNorm and a LeakyReLU unless said otherwise; a conv listing
// several inputs reads their concatenation.
#include <algorithm>

#include "flow4d/error.h"
#include "model/graph_builder.h"

namespace flow4d::model {

namespace {

using Map = ConvStep::Map;
const KernelShape kSpatial{{3, 3, 3, 1}}, kTemporal{{1, 1, 1, 3}}, kFull4D{{3, 3, 3, 3}};

struct BlockContext {
  GraphBuilder& b;
  std::string prefix;  // "network_4D.<BLOCK>"
  int level;

  int conv(const std::string& name, Map map, const KernelShape& k, std::vector<int> in, uint32_t cout,
           const std::string& bn, const std::string& out, Activation act = Activation::LeakyReLU, int residual = -1) {
    const std::string p = prefix + ".";
    return b.conv(
        {p + name, map, k, level, std::move(in), cout, p + bn, out.empty() ? prefix : p + out, act, residual});
  }
};

std::vector<int> join(std::vector<int> a, const std::vector<int>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// STDB-P, the released block: S1 and T1 side by side on x, fused with x by a 1x1 conv (F1); S2 and T2 side
// by side on F1, fused with F1 (the output).
int stdb_parallel(BlockContext c, const BlockChannels& ch, const std::vector<int>& x) {
  const int s1 = c.conv("spatial_conv_1", Map::Submanifold, kSpatial, x, ch.mid, "bn_s_1", "S1");
  const int t1 = c.conv("temporal_conv_1", Map::Submanifold, kTemporal, x, ch.mid, "bn_t_1", "T1");
  const int f1 = c.conv("fusion_conv_1", Map::Identity, {}, join({s1, t1}, x), ch.mid, "bn_fusion_1", "F1");
  const int s2 = c.conv("spatial_conv_2", Map::Submanifold, kSpatial, {f1}, ch.mid, "bn_s_2", "S2");
  const int t2 = c.conv("temporal_conv_2", Map::Submanifold, kTemporal, {f1}, ch.mid, "bn_t_2", "T2");
  return c.conv("fusion_conv_2", Map::Identity, {}, {s2, t2, f1}, ch.out, "bn_fusion_2", "");
}

// STDB-B: the same two spatial and two temporal convs in one chain, spatial then temporal, twice; no fusion.
int stdb_baseline(BlockContext c, const BlockChannels& ch, const std::vector<int>& x) {
  const int s1 = c.conv("spatial_conv_1", Map::Submanifold, kSpatial, x, ch.mid, "bn_s_1", "S1");
  const int t1 = c.conv("temporal_conv_1", Map::Submanifold, kTemporal, {s1}, ch.mid, "bn_t_1", "T1");
  const int s2 = c.conv("spatial_conv_2", Map::Submanifold, kSpatial, {t1}, ch.mid, "bn_s_2", "S2");
  return c.conv("temporal_conv_2", Map::Submanifold, kTemporal, {s2}, ch.out, "bn_t_2", "");
}

// STDB-D: two paths from x, spatial then temporal (S1 -> T1) and temporal then spatial (T2 -> S2), fused
// with x by one 1x1 conv.
int stdb_dual(BlockContext c, const BlockChannels& ch, const std::vector<int>& x) {
  const int s1 = c.conv("spatial_conv_1", Map::Submanifold, kSpatial, x, ch.mid, "bn_s_1", "S1");
  const int t1 = c.conv("temporal_conv_1", Map::Submanifold, kTemporal, {s1}, ch.mid, "bn_t_1", "T1");
  const int t2 = c.conv("temporal_conv_2", Map::Submanifold, kTemporal, x, ch.mid, "bn_t_2", "T2");
  const int s2 = c.conv("spatial_conv_2", Map::Submanifold, kSpatial, {t2}, ch.mid, "bn_s_2", "S2");
  return c.conv("fusion_conv_1", Map::Identity, {}, join({t1, s2}, x), ch.out, "bn_fusion_1", "");
}

// Conv4D, the residual block of full (3,3,3,3) convs: y = act(BN(C2(act(BN(C1(x))))) + shortcut), the
// shortcut being x itself when it is one slot of the output's width, else a 1x1 conv with a BatchNorm and
// no activation (a ResNet projection).
int conv4d_residual(BlockContext c, const BlockChannels& ch, const std::vector<int>& x) {
  const int h = c.conv("conv4d_1", Map::Submanifold, kFull4D, x, ch.mid, "bn_4d_1", "C1");
  const bool identity = x.size() == 1 && c.b.channels(x) == ch.out;
  const int shortcut =
      identity ? x[0] : c.conv("shortcut", Map::Identity, {}, x, ch.out, "bn_shortcut", "shortcut", Activation::None);
  return c.conv("conv4d_2", Map::Submanifold, kFull4D, {h}, ch.out, "bn_4d_2", "", Activation::LeakyReLU, shortcut);
}

}  // namespace

const std::vector<std::string>& block_types() {
  static const std::vector<std::string> types = {"STDB-P", "STDB-B", "STDB-D", "Conv4D"};
  return types;
}

int add_block(GraphBuilder& b, const std::string& block, const std::string& prefix, const BlockChannels& ch, int level,
              const std::vector<int>& x) {
  if (b.channels(x) != ch.in) throw Error("model layout: block '" + prefix + "' reads the wrong width");
  const BlockContext c{b, prefix, level};
  if (block == "STDB-P") return stdb_parallel(c, ch, x);
  if (block == "STDB-B") return stdb_baseline(c, ch, x);
  if (block == "STDB-D") return stdb_dual(c, ch, x);
  if (block == "Conv4D") return conv4d_residual(c, ch, x);
  check_block_type(block);
  throw Error("model layout: block type '" + block + "' has no layout");
}

void check_block_type(const std::string& block) {
  const auto& types = block_types();
  if (std::find(types.begin(), types.end(), block) != types.end()) return;
  std::string known;
  for (const std::string& t : types) known += (known.empty() ? "" : ", ") + t;
  throw Error("model block type '" + block + "' is not known (known: " + known + ")");
}

}  // namespace flow4d::model
