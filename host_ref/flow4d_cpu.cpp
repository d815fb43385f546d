#include "host_ref/flow4d_cpu.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>

#include "flow4d/error.h"
#include "host_ref/kernel_map.h"

namespace flow4d::ref {

Transform relative_transform(const std::array<float, 16>& from, const std::array<float, 16>& to) {
  Eigen::Matrix4d a, b;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a(r, c) = double(from[r * 4 + c]), b(r, c) = double(to[r * 4 + c]);
  const Eigen::Matrix4d t = b.inverse() * a;
  Transform out;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) out.m[r][c] = float(t(r, c));
  return out;
}

ModelInput prepare_input(std::span<const LogFrame> window, const ModelConfig& config) {
  if (window.size() != config.num_frames())
    throw Error("the model needs " + std::to_string(config.num_frames()) + " frames, got " + std::to_string(window.size()));
  ModelInput in;
  const LogFrame& pc1 = window.back();
  for (size_t f = 0; f < window.size(); ++f) {
    const LogFrame& fr = window[f];
    if (fr.xyz.size() % 3) throw Error("frame " + std::to_string(f) + ": points are not a multiple of 3 floats");
    const size_t n = fr.xyz.size() / 3;
    if (!fr.ground.empty() && fr.ground.size() != n)
      throw Error("frame " + std::to_string(f) + ": ground mask has " + std::to_string(fr.ground.size()) +
                  " entries for " + std::to_string(n) + " points");
    for (float v : fr.pose)
      if (!std::isfinite(v)) throw Error("frame " + std::to_string(f) + ": pose is not finite");
    std::vector<float> kept;
    kept.reserve(fr.xyz.size());
    const bool is_pc0 = f + 2 == window.size();
    for (size_t i = 0; i < n; ++i) {
      if (!fr.ground.empty() && fr.ground[i]) continue;
      kept.insert(kept.end(), fr.xyz.begin() + 3 * i, fr.xyz.begin() + 3 * i + 3);
      if (is_pc0) in.pc0_kept.push_back(uint32_t(i));
    }
    in.points.push_back(std::move(kept));
    in.to_reference.push_back(f + 1 == window.size() ? Transform::identity() : relative_transform(fr.pose, pc1.pose));
    if (is_pc0) in.pc0_points = uint32_t(n);
  }
  in.pc0_to_pc1 = in.to_reference[window.size() - 2];
  return in;
}

SceneFlow compose_flow(std::span<const float> pc0_xyz, const ModelInput& in, const ModelOutput& out) {
  SceneFlow s;
  const size_t n = pc0_xyz.size() / 3;
  s.flow.resize(3 * n);
  s.is_dynamic.assign(n, 0);
  for (size_t i = 0; i < n; ++i) {
    const auto p = warp_point(in.pc0_to_pc1, pc0_xyz[3 * i], pc0_xyz[3 * i + 1], pc0_xyz[3 * i + 2]);
    for (int a = 0; a < 3; ++a) s.flow[3 * i + a] = p[a] - pc0_xyz[3 * i + a];
  }
  for (size_t j = 0; j < in.pc0_kept.size(); ++j) {
    if (out.pc0_site[j] < 0) continue;
    const size_t i = in.pc0_kept[j];
    const float* r = &out.residual[3 * j];
    for (int a = 0; a < 3; ++a) s.flow[3 * i + a] += r[a];
    s.is_dynamic[i] = std::sqrt(double(r[0]) * r[0] + double(r[1]) * r[1] + double(r[2]) * r[2]) >= 0.05;
  }
  return s;
}

RowMatrix vfe_features(const Voxelization& v, const VoxelSpec& spec) {
  const size_t n = v.point_site.size();
  RowMatrix f = RowMatrix::Zero(n, 9);
  const float half = spec.voxel / 2;
  for (size_t i = 0; i < n; ++i) {
    const int32_t s = v.point_site[i];
    if (s < 0) continue;
    const Coord c = v.sites.coord(size_t(s));
    const int32_t cell[3] = {c.x, c.y, c.z};
    for (int a = 0; a < 3; ++a) {
      const float p = v.warped[3 * i + a];
      const float centre = (float(cell[a]) * spec.voxel + half) + spec.min[a];
      f(i, a) = p;
      f(i, 3 + a) = p - v.site_mean[3 * size_t(s) + a];
      f(i, 6 + a) = p - centre;
    }
  }
  return f;
}

namespace {

// Site sets of every level and the maps between them, each built once, on demand.
class NetworkMaps {
 public:
  explicit NetworkMaps(const SiteSet& level0) {
    levels_.push_back(level0);
    for (int l = 0; l + 1 < Flow4DGraph::kLevels; ++l) {
      pools_.push_back(downsample(levels_[l], Flow4DGraph::pool_stride(l)));
      levels_.push_back(pools_.back().out);
    }
  }
  const SiteSet& level(int l) const { return levels_[l]; }
  // The map a step reads through; nullptr for the identity (1x1x1x1) map.
  const KernelMap* map_for(const ConvStep& s) {
    switch (s.map) {
      case ConvStep::Map::Submanifold: {
        auto key = std::make_pair(s.level, s.kernel.k);
        if (!submanifold_.count(key)) submanifold_[key] = submanifold_map(levels_[s.level], s.kernel);
        return &submanifold_[key];
      }
      case ConvStep::Map::Pool: return &pools_[s.level - 1].map;
      case ConvStep::Map::Inverse:
        if (!inverse_.count(s.level)) inverse_[s.level] = inverse_map(pools_[s.level]);
        return &inverse_[s.level];
      case ConvStep::Map::Identity: return nullptr;
    }
    return nullptr;
  }

 private:
  std::vector<SiteSet> levels_;
  std::vector<Downsample> pools_;
  std::map<std::pair<int, std::array<int32_t, 4>>, KernelMap> submanifold_;
  std::map<int, KernelMap> inverse_;
};

Voxelization voxelize_input(const Flow4DGraph& g, const ModelInput& in) {
  const ModelConfig& cfg = g.config;
  if (in.points.size() != cfg.num_frames()) throw Error("the model input has the wrong number of frames");
  std::vector<FramePoints> frames;
  for (uint32_t t = 0; t < cfg.num_frames(); ++t) frames.push_back({in.points[t], in.to_reference[t], t});
  return voxelize(frames, cfg.voxels);
}

}  // namespace

uint64_t network_flops(const Flow4DGraph& g, const ModelInput& in) {
  NetworkMaps maps(voxelize_input(g, in).sites);
  uint64_t flops = 0;
  for (const ConvStep& s : g.steps) {
    const KernelMap* map = maps.map_for(s);
    for (int slot : s.inputs) {
      const uint64_t cin = g.slot_channels[slot];
      if (!map) {
        flops += 2 * uint64_t(maps.level(s.level).size()) * cin * s.cout;
        continue;
      }
      const uint64_t pairs = std::count_if(map->table.begin(), map->table.end(), [](int32_t i) { return i >= 0; });
      flops += 2 * pairs * cin * s.cout;
    }
  }
  return flops;
}

ModelOutput run_flow4d_cpu(const Flow4DGraph& g, const ModelInput& in, bool keep_layers, const StageTimer& timer) {
  const ModelConfig& cfg = g.config;
  auto t0 = std::chrono::steady_clock::now();
  auto lap = [&](const char* stage, const std::string& layer = {}) {
    const auto now = std::chrono::steady_clock::now();
    if (timer) timer(stage, layer, std::chrono::duration<double, std::milli>(now - t0).count());
    t0 = now;
  };
  const Voxelization v = voxelize_input(g, in);

  ModelOutput out;
  out.sites = uint32_t(v.sites.size());
  const RowMatrix features = vfe_features(v, cfg.voxels);
  const RowMatrix point_feats = linear_rows(features, g.vfe_w, {g.vfe_b.data(), Activation::ReLU});
  std::vector<RowMatrix> slots(g.slot_names.size());
  slots[g.input_slot] = segment_mean(point_feats, v);
  lap("voxelize + VFE");

  NetworkMaps maps(v.sites);
  for (const ConvStep& s : g.steps) maps.map_for(s);  // every map up front, so they are timed as one stage
  lap("kernel maps");
  const std::vector<int> last_use = g.slot_last_use();
  for (size_t i = 0; i < g.steps.size(); ++i) {
    const ConvStep& s = g.steps[i];
    const KernelMap* map = maps.map_for(s);
    const uint32_t n_out = uint32_t(maps.level(s.level).size());
    std::vector<ConvTerm> terms;
    for (size_t j = 0; j < s.inputs.size(); ++j) terms.push_back({&slots[s.inputs[j]], map, &s.weights[j]});
    if (n_out == 0) {
      slots[s.output] = RowMatrix::Zero(0, s.cout);
      continue;
    }
    slots[s.output] = sparse_conv(terms, {s.bias.empty() ? nullptr : s.bias.data(), s.act, 0.01f});
    if (!keep_layers)  // a slot nobody reads again is freed, as the Vulkan executor's memory plan reuses it
      for (int in : s.inputs)
        if (last_use[in] == int(i)) slots[in] = RowMatrix();
    lap("4D network", s.name);
  }

  // Point head on pc0's points (time index num_frames - 2).
  uint32_t base = 0;
  for (uint32_t t = 0; t + 2 < cfg.num_frames(); ++t) base += uint32_t(in.points[t].size() / 3);
  const uint32_t n0 = uint32_t(in.points[cfg.num_frames() - 2].size() / 3);
  out.pc0_site.assign(v.point_site.begin() + base, v.point_site.begin() + base + n0);
  const RowMatrix voxel_of_point = gather_rows(slots[g.output_slot], out.pc0_site);
  const RowMatrix head_in = concat_rows(voxel_of_point, point_feats.middleRows(base, n0));
  const RowMatrix hidden = linear_rows(head_in, g.head_w1, {g.head_b1.data(), Activation::ReLU});
  RowMatrix residual = linear_rows(hidden, g.head_w2, {g.head_b2.data(), Activation::None});
  for (uint32_t j = 0; j < n0; ++j)
    if (out.pc0_site[j] < 0) residual.row(j).setZero();
  out.residual.assign(residual.data(), residual.data() + residual.size());
  lap("head");

  if (keep_layers) {
    out.layers["point features"] = point_feats;
    for (size_t i = 0; i < slots.size(); ++i) out.layers[g.slot_names[i]] = std::move(slots[i]);
    out.layers["head hidden"] = hidden;
    out.layers["residual flow"] = residual;
  }
  return out;
}

}  // namespace flow4d::ref
