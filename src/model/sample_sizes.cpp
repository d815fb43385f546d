#include "model/sample_sizes.h"

#include <algorithm>
#include <bit>

namespace flow4d::model {

namespace {

// A level's size for the next sample: 1/16 and 64 rows above this one's count, rounded up to a sixteenth
// of a power of two, so counts that drift between sweeps keep one size (and the buffer pool its buffers)
// and rarely outgrow it. The rows past the count cost little: empty rows issue no conv work.
uint32_t guessed_size(uint32_t sites) {
  const uint64_t want = uint64_t(sites) + sites / 16 + 64;
  const uint64_t step = std::max<uint64_t>(64, std::bit_floor(want) / 16);
  return uint32_t(std::min<uint64_t>((want + step - 1) / step * step, UINT32_MAX));
}

std::vector<uint32_t> guessed_sizes(const std::vector<uint32_t>& counts) {
  std::vector<uint32_t> sizes;
  for (uint32_t n : counts) sizes.push_back(guessed_size(n));
  return sizes;
}

// The frames' points padded for a recording that later windows can reuse: every frame to one count, 1/32
// above the largest frame's, rounded up to a sixteenth of a power of two. One count for all frames, so a
// sweep with many points does not make the recording unfit at each place it takes as the window moves on.
uint32_t most_points(const ModelInput& in) {
  size_t most = 0;
  for (const auto& frame : in.points) most = std::max(most, frame.size() / 3);
  return uint32_t(std::min<size_t>(most, UINT32_MAX));
}
uint32_t padded_points(uint32_t n) {
  if (n == 0) return 0;
  const uint64_t want = uint64_t(n) + n / 32;
  const uint64_t step = std::max<uint64_t>(64, std::bit_floor(want) / 16);
  return uint32_t(std::min<uint64_t>((want + step - 1) / step * step, UINT32_MAX));
}

// `have` fits a need of `need` (padded or guessed): no smaller, and at most a quarter larger, past which
// recording again at the smaller size costs less than the work on padding.
bool fits(uint32_t have, uint32_t need, uint32_t least) { return least <= have && have <= uint64_t(need) + need / 4; }

}  // namespace

const std::vector<uint32_t>& SampleSizes::pad_frames(const ModelInput& in, uint64_t point_limit) {
  const uint32_t pad_to = padded_points(most_points(in));
  // Only a recording at guessed sizes can be kept, so only then is padding worth its work.
  const bool pad = reuse && guess && uint64_t(pad_to) * in.points.size() <= point_limit;
  padded_.clear();
  for (const auto& frame : in.points) padded_.push_back(pad ? pad_to : uint32_t(frame.size() / 3));
  return padded_;
}

const std::vector<uint32_t>* SampleSizes::guesses(size_t levels) const {
  return guess && next_.size() == levels ? &next_ : nullptr;
}

void SampleSizes::learn(const std::vector<uint32_t>& counts) { next_ = guessed_sizes(counts); }

bool SampleSizes::observe(const std::vector<uint32_t>& real, const std::vector<uint32_t>& recorded_at) {
  real_ = real;
  next_ = guessed_sizes(real);
  for (size_t l = 0; l < recorded_at.size(); ++l)
    if (real_[l] > recorded_at[l]) return false;
  return true;
}

void SampleSizes::keep(const std::vector<uint32_t>& recorded_at, bool keep_layers) {
  kept_ = Kept{padded_, recorded_at, keep_layers};
}

bool SampleSizes::fits_kept(const ModelInput& in, bool keep_layers) const {
  if (!kept_ || kept_->keep_layers != keep_layers || in.points.size() != kept_->padded.size()) return false;
  const uint32_t most = most_points(in);
  for (size_t t = 0; t < in.points.size(); ++t) {
    const uint32_t n = uint32_t(in.points[t].size() / 3);
    if (!fits(kept_->padded[t], padded_points(most), n)) return false;
  }
  // The last sample's site counts stand for this one's, which are known only once it has run (a level
  // this sample outgrows is found then, and the sample recorded at sizes that fit).
  if (next_.size() != kept_->sizes.size() || real_.size() != kept_->sizes.size()) return false;
  for (size_t l = 0; l < next_.size(); ++l)
    if (!fits(kept_->sizes[l], next_[l], real_[l])) return false;
  return true;
}

}  // namespace flow4d::model
