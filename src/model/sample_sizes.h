#pragma once
// What the Vulkan executor records a sample at, and whether the next sample may replay that recording:
// every level's size guessed from the sample before (a little larger, rounded, so counts that drift
// between sweeps keep one size and one set of pooled buffers), each frame's points padded to one count so
// later windows fit the recording, and the kept recording's fit. Host bookkeeping only: VulkanNetwork
// (model/vulkan_network.h) records and runs, this decides the sizes.
#include <cstdint>
#include <optional>
#include <vector>

#include "model/window_input.h"

namespace flow4d::model {

class SampleSizes {
 public:
  bool guess = true;  // record at guessed sizes (one host wait a sample); off: wait for every level's count
  bool reuse = true;  // keep a recording at guessed sizes for the next samples to replay

  // Each frame's points as this sample is recorded: padded to one count where a kept recording could
  // serve later windows (guesses and reuse on, and the padded window within `point_limit`), else its own.
  const std::vector<uint32_t>& pad_frames(const ModelInput& in, uint64_t point_limit);
  // Every level's guessed size for this sample, when there are guesses for `levels` levels.
  const std::vector<uint32_t>* guesses(size_t levels) const;
  // The first sample's counts from a run of its own pooling: the guesses it is recorded at.
  void learn(const std::vector<uint32_t>& counts);
  // After the run: every level's real count, and the next sample's guesses from them. False when a level
  // outgrew `recorded_at` (the sample is recorded again at sizes that fit).
  bool observe(const std::vector<uint32_t>& real, const std::vector<uint32_t>& recorded_at);
  const std::vector<uint32_t>& real() const { return real_; }
  const std::vector<uint32_t>& padded() const { return padded_; }  // this sample's frames, from pad_frames

  // The sample just run at `recorded_at` (its padding from pad_frames) is kept for replay.
  void keep(const std::vector<uint32_t>& recorded_at, bool keep_layers);
  void drop_kept() { kept_.reset(); }
  bool has_kept() const { return kept_.has_value(); }
  // The kept recording serves `in`: the same frame count and layer keeping, every frame's points no more
  // than it was padded to and its padding not much more than `in` would get, and every level's guess the
  // kept size or a little smaller (the last sample's counts stand for this one's until it has run).
  bool fits_kept(const ModelInput& in, bool keep_layers) const;

 private:
  struct Kept {
    std::vector<uint32_t> padded;  // each frame's points, padding included
    std::vector<uint32_t> sizes;   // each level's size
    bool keep_layers = false;
  };
  std::optional<Kept> kept_;
  std::vector<uint32_t> next_;    // every level's guessed size for the next sample (empty: none yet)
  std::vector<uint32_t> padded_;  // this sample's frames as recorded
  std::vector<uint32_t> real_;    // this sample's real counts, known after the run
};

}  // namespace flow4d::model
