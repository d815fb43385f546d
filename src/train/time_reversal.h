#pragma once
// A training window seen backwards in time: pc0 is frame k, pc1 is frame k - 1, the history is k + 1,
// k + 2, ... A network that reads the direction of motion from the order of the sweeps predicts the
// reverse motion there; one that reads it from the scene (the side of the road, the way a car faces) is
// wrong on every such sample, so training with reversed windows takes that shortcut away.
//
// The labels are exact, not a constant-velocity guess: a generated log's bodies are rigid, so each
// instance's motion from frame k - 1 to frame k is the rigid map that its frame k - 1 points' forward flow
// describes, and the motion of frame k's points back to frame k - 1 is that map's inverse.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "train/sample.h"

namespace flow4d::train {

// The frames of the reversed window whose pc0 is frame k (1 <= k < frames), oldest first as the model
// reads them: [k + F - 2, ..., k + 1, k, k - 1], the history clamped to the log's last frame as a forward
// window's is clamped to its first.
std::vector<size_t> reversed_window_indices(size_t k, uint32_t num_frames, size_t total);

// Frame k with `flow` replaced by each point's motion to frame k - 1 (its destination in frame k - 1's
// ego coordinates minus the point, the convention of forward flow) and `flow_is_valid` cleared where that
// motion is unknown: an instance with no usable points in frame k - 1 (it came into view), too few or
// collinear ones to fix a rigid map, or points whose forward flow is not one rigid map. Points of no
// instance (id 0) are static and move by the ego motion alone. Throws flow4d::Error for a log without
// instance ids (flow_instance_id), which reversal needs, or for k outside 1 .. frames - 1.
io::FrameData backward_truth(const LogFrames& log, size_t k);

// Whether the pair (target, target + 1) can be read backwards: both frames carry instance ids. A
// generated log's last frame carries none (it has no ground truth), so its last pair is read forward.
bool can_reverse(const LogFrames& log, size_t target);

// The whole log backwards (`flow4d transform --reverse`): frame r holds frame n - 1 - r's points, pose and
// masks under frame r's timestamp (so the timestamps still ascend), and its flow is backward_truth's, towards
// frame r + 1; a frame whose pair cannot be reversed (the original first, and a frame after one without
// instance ids) carries no ground truth, so eval skips it. Throws as backward_truth does when no pair can.
std::vector<io::FrameData> reversed_log(const LogFrames& log);

}  // namespace flow4d::train
