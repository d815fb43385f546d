#pragma once
// The scene-flow metrics users compare against, as OpenSceneFlow's local evaluation computes them
// (docs/metrics.md): Three-way EPE with Dynamic IoU, and Bucketed Normalized EPE.
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace flow4d::eval {

// One frame's evaluation inputs, 3 floats per point where a vector.
struct FrameInput {
  std::span<const float> points, pred, gt, pose_flow;
  std::span<const uint8_t> valid;     // flow_is_valid
  std::span<const uint8_t> category;  // 0 = background, 1..30 AV2 classes
  std::span<const uint8_t> mask;      // evaluation mask (non-ground, eval_mask where present); empty = all
};

inline constexpr double kRadius = 35.0, kDynamic = 0.05;

struct ThreeWay {
  double fd = 0, bs = 0, fs = 0;        // mean EPE: foreground dynamic, background static, foreground static
  double iou = 0;                       // dynamic IoU
  size_t n_fd = 0, n_bs = 0, n_fs = 0;  // points in each subset
  double sum_fd = 0, sum_bs = 0, sum_fs = 0;
  size_t tp = 0, fp = 0, fn = 0;
  double three_way() const { return (fd + bs + fs) / 3; }
};
ThreeWay three_way_frame(const FrameInput& f);

// Bucketed Normalized EPE: meta-classes x 51 speed buckets.
enum MetaClass { kBackground, kCar, kOtherVehicles, kPedestrian, kWheeledVru, kMetaClasses };
const char* meta_class_name(int c);
int meta_class_of(uint8_t category);  // -1: not evaluated (signs, barrels, cones, animals)
inline constexpr int kBuckets = 51;   // [0, 0.04) static, then 0.04 wide to 2.0, then [2.0, inf)
int speed_bucket(double speed);

struct BucketCell {
  size_t count = 0;
  double epe_sum = 0, speed_sum = 0;  // merged count-weighted: mean = sum / count
};
struct Bucketed {
  std::array<std::array<BucketCell, kBuckets>, kMetaClasses> cells{};
  void add(const Bucketed& other);
};
Bucketed bucketed_frame(const FrameInput& f);

struct BucketedSummary {
  std::array<double, kMetaClasses> static_epe, dynamic_epe;  // NaN where the class has no value
  double mean_static = 0, mean_dynamic = 0;                  // over classes with a value
};
BucketedSummary summarize(const Bucketed& b);

// Whether a model moves the points that truly move the right way, per meta-class, on the points the
// metrics look at whose true motion relative to the ego (gt - pose flow) is at least kDynamic: the
// predicted relative motion's length as a fraction of the true one's, the cosine between the two (0 where
// nothing is predicted), and how many are predicted across the true direction (at least 1 cm predicted, at
// 67.5-112.5 degrees). The EPE says a class is wrong; this says whether in speed or in direction.
inline constexpr double kAcrossCosine = 0.38268343236508984;  // cos(67.5 degrees)
struct DirectionCell {
  size_t count = 0, across = 0;
  double length_ratio_sum = 0, cosine_sum = 0;
};
struct Directions {
  std::array<DirectionCell, kMetaClasses> cells{};  // kBackground stays empty
  void add(const Directions& other);
};
Directions directions_frame(const FrameInput& f);

// Over a dataset.
struct Report {
  size_t frames = 0;
  ThreeWay frame_mean;      // per-frame values averaged over frames (an empty subset counts 0.0)
  ThreeWay count_weighted;  // pooled over all points
  Bucketed bucketed;
  BucketedSummary bucketed_summary;
  Directions directions;
  void add(const ThreeWay& t, const Bucketed& b, const Directions& d = {});
  void finish();
  std::string table() const;
  std::string directions_table() const;
  std::string json() const;

 private:
  std::vector<ThreeWay> per_frame_;
};

}  // namespace flow4d::eval
