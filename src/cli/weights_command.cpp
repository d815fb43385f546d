// `flow4d weights`: what a converted checkpoint holds, checked the way infer would load it.
#include <cstdio>

#include "commands.h"
#include "flow4d/model.h"

namespace flow4d::cli {

Action add_weights_command(CLI::App& app, const GlobalOptions&) {
  auto* sub = app.add_subcommand("weights", "Check a converted checkpoint and print its model configuration");
  static std::string path;
  sub->add_option("file", path, ".safetensors written by tools/convert_checkpoint.py")->required();
  return [] {
    const ModelInfo m = Model::load(path).info();
    std::printf("%s: %s, %u frames, voxel %.3g m, range [%g, %g, %g] .. [%g, %g, %g], grid %u x %u x %u x %u\n",
                path.c_str(), m.description.c_str(), m.frames, m.voxel_size, m.range_min[0], m.range_min[1],
                m.range_min[2], m.range_max[0], m.range_max[1], m.range_max[2], m.grid[0], m.grid[1], m.grid[2],
                m.grid[3]);
    std::printf("  %llu learnable parameters; %zu sparse convs after BatchNorm folding (%llu values)\n",
                static_cast<unsigned long long>(m.parameters), m.convs,
                static_cast<unsigned long long>(m.folded_values));
    return 0;
  };
}

}  // namespace flow4d::cli
