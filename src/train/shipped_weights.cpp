#include "train/shipped_weights.h"

#include <cstdlib>
#include <filesystem>
#include <vector>

#include "flow4d/error.h"

namespace flow4d::train {

const ShippedWeights& shipped_weights(uint32_t frames, const std::string& model) {
  static const ShippedWeights two{
      "flow4d-2f-synth.safetensors",
      "trained by flow4d train on 1,500 generated --variety logs (seeds 1-1500, 32 beams x 720 "
      "steps), 2 frames: 7,000 steps on seeds 1-500, then 6,000 on all (docs/training.md)",
      32, 720};
  static const ShippedWeights five{
      "flow4d-5f-synth.safetensors",
      "trained by flow4d train from the 2-frame weights on 2,100 generated --variety logs "
      "(seeds 1-2100, 32 beams x 720 steps), 5 frames: 6,000 steps of the DeFlow loss, then "
      "3,000 with errors relative to speed (docs/training.md)",
      32, 720};
  static const ShippedWeights deltaflow_two{
      "deltaflow-2f-synth.safetensors",
      "DeltaFlow (MinkUNet18) trained by flow4d train on 500 generated --variety logs (seeds 1-500, 32 beams "
      "x 720 steps), 2 frames, 7,000 steps from random weights (docs/training.md)",
      32, 720};
  if (model == "deltaflow") {
    if (frames == 2) return deltaflow_two;
    throw Error("there are shipped DeltaFlow weights for 2 frames, not " + std::to_string(frames) +
                " (pass --weights FILE or --untrained)");
  }
  if (model != "flow4d") throw Error("there are shipped weights of flow4d and deltaflow, not of '" + model + "'");
  if (frames == 2) return two;
  if (frames == 5) return five;
  throw Error("there are shipped weights for 2 and 5 frames, not " + std::to_string(frames) +
              " (pass --weights FILE or --untrained)");
}

std::string shipped_weights_path(uint32_t frames, const std::string& weights_dir, const std::string& model) {
  namespace fs = std::filesystem;
  const std::string file = shipped_weights(frames, model).file;
  if (const std::string& d = weights_dir; !d.empty()) {  // an override is used or refused, never skipped
    if (fs::is_regular_file(fs::path(d) / file)) return (fs::path(d) / file).string();
    throw Error("FLOW4D_WEIGHTS_DIR is '" + d + "', which holds no " + file);
  }
  std::vector<fs::path> places;
  std::error_code ec;  // an installed flow4d finds the prefix it runs from, wherever that was installed
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) places.push_back(exe.parent_path().parent_path() / "share" / "flow4d" / "weights");
  places.push_back(FLOW4D_WEIGHTS_SOURCE_DIR);
  places.push_back(FLOW4D_WEIGHTS_INSTALL_DIR);
  std::string looked;
  for (const fs::path& p : places) {
    if (fs::is_regular_file(p / file)) return (p / file).string();
    looked += (looked.empty() ? "" : ", ") + p.string();
  }
  throw Error("the shipped weights " + file + " are not in " + looked +
              " (set FLOW4D_WEIGHTS_DIR, or pass --weights FILE or --untrained)");
}

}  // namespace flow4d::train
