// `flow4d weights`: what a converted checkpoint holds, checked the way infer would load it.
#include <cstdio>

#include "cli/commands.h"
#include "io/safetensors.h"
#include "model/weights.h"

namespace flow4d::cli {

Action add_weights_command(CLI::App& app, const GlobalOptions&) {
  auto* sub = app.add_subcommand("weights", "Check a converted checkpoint and print its model configuration");
  static std::string path;
  sub->add_option("file", path, ".safetensors written by tools/convert_checkpoint.py")->required();
  return [] {
    const ref::Flow4DGraph g = model::load_graph(path);
    const auto& v = g.config.voxels;
    const ref::Grid grid = v.grid();
    uint64_t learnable = 0;
    for (const auto& [key, shape] : ref::flow4d_tensor_shapes()) {
      if (key.find("running_") != std::string::npos) continue;
      uint64_t n = 1;
      for (int64_t d : shape) n *= uint64_t(d);
      learnable += n;
    }
    std::printf("%s: Flow4D %s, %u frames, voxel %.3g m, range [%g, %g, %g] .. [%g, %g, %g], grid %u x %u x %u x %u\n",
                path.c_str(), g.config.block.c_str(), g.config.num_frames(), v.voxel, v.min[0], v.min[1], v.min[2],
                v.max[0], v.max[1], v.max[2], grid.x, grid.y, grid.z, grid.t);
    std::printf("  %llu learnable parameters; %zu sparse convs after BatchNorm folding (%llu values)\n",
                static_cast<unsigned long long>(learnable), g.steps.size(),
                static_cast<unsigned long long>(g.parameter_count()));
    return 0;
  };
}

}  // namespace flow4d::cli
