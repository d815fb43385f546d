// Loads Flow4D weights, predicts scene flow for one frame of an OpenSceneFlow log and prints a summary.
//
//   predict_window LOG.h5 TARGET [--weights W.safetensors] [--backend vulkan|cpu] [--output FLOW.h5]
//
// Without --weights it runs deterministic untrained weights (the flow then only shows the engine working).
#include <flow4d/engine.h>
#include <flow4d/error.h>
#include <flow4d/opensceneflow.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s LOG.h5 TARGET [--weights W] [--backend vulkan|cpu] [--output FLOW.h5]\n", argv[0]);
    return 2;
  }
  std::string weights, backend = "vulkan", output;
  for (int i = 3; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag == "--weights")
      weights = argv[i + 1];
    else if (flag == "--backend")
      backend = argv[i + 1];
    else if (flag == "--output")
      output = argv[i + 1];
    else {
      std::fprintf(stderr, "unknown option %s\n", flag.c_str());
      return 2;
    }
  }
  try {
    const flow4d::Model model = weights.empty() ? flow4d::Model::untrained() : flow4d::Model::load(weights);
    flow4d::Engine engine(model, {.backend = flow4d::backend_from_string(backend)});

    // The window for TARGET: the frames before it (clamped at the log's start), itself, and the next one.
    flow4d::OpenSceneFlowLog log(argv[1]);
    const long target = std::atol(argv[2]);
    if (target < 0 || size_t(target) + 1 >= log.size()) throw flow4d::Error("TARGET needs a next frame in the log");
    std::vector<flow4d::Frame> frames;
    for (long i = target - long(model.info().frames) + 2; i <= target + 1; ++i)
      frames.push_back(log.read(size_t(i < 0 ? 0 : i)));
    std::vector<flow4d::FrameView> window;
    for (const auto& f : frames) window.push_back(f.view());

    const flow4d::Prediction p = engine.predict(window);
    size_t dynamic = 0;
    double mean_speed = 0;
    for (size_t i = 0; i < p.size(); ++i) {
      dynamic += p.is_dynamic[i];
      mean_speed += std::hypot(p.flow[3 * i], p.flow[3 * i + 1], p.flow[3 * i + 2]) / 0.1 / double(p.size());
    }
    std::printf("frame %s: %zu points, %u occupied voxels, %zu dynamic, mean speed %.2f m/s (%s on %s)\n",
                p.timestamp.c_str(), p.size(), p.sites, dynamic, mean_speed, model.info().source.c_str(),
                engine.device_name().c_str());
    if (!output.empty()) {
      flow4d::FlowFileSink sink(output);
      sink.write(p);
      sink.commit();
    }
  } catch (const flow4d::Error& e) {
    std::fprintf(stderr, "predict_window: %s\n", e.what());
    return 1;
  }
  return 0;
}
