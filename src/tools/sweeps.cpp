// SweepDirectory: sweep files and a trajectory as a FrameSource.
#include "flow4d/sweeps.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "flow4d/error.h"
#include "formats/npy.h"
#include "formats/point_cloud.h"
#include "formats/poses.h"
#include "io/output_path.h"
#include "core/rigid.h"
#include "core/hidden.h"

namespace flow4d {

namespace fs = std::filesystem;

PoseFormat pose_format_from_string(const std::string& name) {
  if (name == "kitti") return PoseFormat::Kitti;
  if (name == "tum") return PoseFormat::Tum;
  throw Error("unknown pose format '" + name + "' (kitti or tum)");
}

namespace {

bool digits(const std::string& s) { return !s.empty() && s.find_first_not_of("0123456789") == std::string::npos; }

// Numbers by value (shorter digit strings first), anything else by name.
bool sweep_less(const std::filesystem::path& a, const std::filesystem::path& b) {
  const std::string x = a.stem().string(), y = b.stem().string();
  if (digits(x) && digits(y) && x.size() != y.size()) return x.size() < y.size();
  return a.filename().string() < b.filename().string();
}

double stem_seconds(const std::string& stem, const std::string& file) {
  if (digits(stem) && stem.size() >= 16) return std::strtod(stem.c_str(), nullptr) * 1e-9;  // nanoseconds
  char* end = nullptr;
  const double t = std::strtod(stem.c_str(), &end);
  if (stem.empty() || *end || !std::isfinite(t))
    throw Error("sweep '" + file +
                "': matching poses by timestamp needs file names that are times (seconds, or nanoseconds)");
  return t;
}

std::vector<std::filesystem::path> list_sweeps(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw Error("'" + dir + "' is not a directory of sweeps");
  std::vector<fs::path> files;
  std::string ext;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file() || !io::is_point_cloud_file(e.path().string())) continue;
    std::string x = e.path().extension().string();
    std::transform(x.begin(), x.end(), x.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    if (!ext.empty() && x != ext)
      throw Error("'" + dir + "' mixes " + ext + " and " + x + " sweeps; keep one format per directory");
    ext = x;
    files.push_back(e.path());
  }
  if (files.empty()) throw Error("'" + dir + "' holds no .bin, .pcd or .ply sweep");
  std::sort(files.begin(), files.end(), sweep_less);
  return files;
}

}  // namespace

struct FLOW4D_HIDDEN SweepDirectory::Impl {
  std::string dir;
  std::vector<std::string> files, stems;
  std::vector<io::Pose> poses;  // of the vehicle, per sweep
  SweepOptions options;
  bool moved = false;  // a non-identity extrinsic
  io::Pose extrinsic{};

  void match(const std::vector<io::TimedPose>& trajectory);
};

void SweepDirectory::Impl::match(const std::vector<io::TimedPose>& trajectory) {
  if (options.match == PoseMatch::ByOrder) {
    if (trajectory.size() != files.size())
      throw Error("'" + options.poses + "' has " + std::to_string(trajectory.size()) + " poses for " +
                  std::to_string(files.size()) + " sweeps in '" + dir +
                  "' (matched by order, the counts must be equal)");
    for (const auto& t : trajectory) poses.push_back(t.pose);
    return;
  }
  for (size_t i = 0; i < files.size(); ++i) {
    const double t = stem_seconds(stems[i], files[i]);
    const auto it = std::lower_bound(trajectory.begin(), trajectory.end(), t,
                                     [](const io::TimedPose& p, double v) { return p.time < v; });
    const io::TimedPose* best = nullptr;
    for (auto c : {it, it == trajectory.begin() ? it : std::prev(it)})
      if (c != trajectory.end() && (!best || std::abs(c->time - t) < std::abs(best->time - t))) best = &*c;
    if (!best || std::abs(best->time - t) > options.match_tolerance_s)
      throw Error("sweep '" + files[i] + "' (t = " + std::to_string(t) + " s) has no pose within " +
                  std::to_string(options.match_tolerance_s) + " s in '" + options.poses + "'");
    poses.push_back(best->pose);
  }
}

SweepDirectory::SweepDirectory(const std::string& dir, const SweepOptions& o) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.dir = dir;
  m.options = o;
  if (!(o.match_tolerance_s >= 0) || !std::isfinite(o.match_tolerance_s))
    throw Error("--match-tolerance " + std::to_string(o.match_tolerance_s) + " is not a time: give seconds >= 0");
  for (const auto& f : list_sweeps(dir)) {
    m.files.push_back(f.string());
    m.stems.push_back(f.stem().string());
  }
  if (o.poses.empty()) throw Error("sweeps in '" + dir + "' need a trajectory (--poses FILE)");
  const auto trajectory =
      o.pose_format == PoseFormat::Kitti ? io::read_kitti_poses(o.poses, o.calib) : io::read_tum_trajectory(o.poses);
  for (int i = 0; i < 16; ++i) m.extrinsic[i] = double(o.extrinsic[i]);
  core::check_rigid(m.extrinsic, "the extrinsic (sensor -> vehicle)");
  m.moved = o.extrinsic != kIdentityPose;
  m.match(trajectory);
  if (m.moved)  // world = pose_sensor * p = (pose_sensor * E^-1) * (E p)
    for (auto& p : m.poses) p = io::multiply(p, io::rigid_inverse(m.extrinsic));
}

SweepDirectory::~SweepDirectory() = default;
size_t SweepDirectory::size() const { return impl_->files.size(); }
std::string SweepDirectory::timestamp(size_t index) const { return impl_->stems.at(index); }
std::string SweepDirectory::name() const { return impl_->dir; }
const std::string& SweepDirectory::file(size_t index) const { return impl_->files.at(index); }

std::vector<std::string> SweepDirectory::files() const {
  std::vector<std::string> all{impl_->dir, impl_->options.poses, impl_->options.calib};
  all.insert(all.end(), impl_->files.begin(), impl_->files.end());
  return all;
}

Frame SweepDirectory::read(size_t index) {
  const Impl& m = *impl_;
  Frame f = read_sweep_file(m.files.at(index));
  f.timestamp = m.stems[index];
  for (int i = 0; i < 16; ++i) f.pose[i] = float(m.poses[index][i]);
  if (m.options.ground == GroundSource::None)
    f.ground.clear();
  else if (f.ground.empty())
    throw Error("sweep '" + m.files[index] +
                "' has no 'ground' field; give --ground none to run every point through the model");
  if (m.moved) {
    const auto& e = m.extrinsic;
    for (size_t i = 0; i < f.size(); ++i) {
      const double x = f.points[3 * i], y = f.points[3 * i + 1], z = f.points[3 * i + 2];
      for (int r = 0; r < 3; ++r)
        f.points[3 * i + r] = float(e[r * 4] * x + e[r * 4 + 1] * y + e[r * 4 + 2] * z + e[r * 4 + 3]);
    }
  }
  return f;
}

struct FLOW4D_HIDDEN NpyFlowSink::Impl {
  std::string dir;
  bool force;
  io::TempDir partial;  // beside `dir`, published whole by commit()
};

NpyFlowSink::NpyFlowSink(const std::string& dir, bool force, const std::vector<std::string>& inputs) {
  if (const std::string* in = io::Inputs(inputs).find(dir))
    throw Error("output directory '" + dir + "' is the input '" + *in + "'; choose another");
  std::error_code ec;
  if (fs::exists(fs::symlink_status(dir, ec)) && !force)
    throw Error("output directory '" + dir + "' exists; give --force to replace it");
  io::check_writable_beside(dir);
  impl_.reset(new Impl{dir, force, io::TempDir(dir)});
}

NpyFlowSink::~NpyFlowSink() = default;  // without commit(), the TempDir removes what was written

void NpyFlowSink::write(const Prediction& p) {
  io::check_path_component(p.timestamp, "frame name");
  const std::string base = impl_->partial.path() + "/" + p.timestamp;
  io::write_file_atomically(base + "_flow.npy", io::npy_float32(p.flow, p.size(), 3), io::Existing::refuse);
  io::write_file_atomically(base + "_dynamic.npy", io::npy_bool(p.is_dynamic), io::Existing::refuse);
}

void NpyFlowSink::commit() { impl_->partial.publish(io::existing_for(impl_->force)); }

Frame read_sweep_file(const std::string& path) {
  io::PointCloud c = io::read_point_cloud(path);
  Frame f;
  f.timestamp = std::filesystem::path(path).stem().string();
  f.points = std::move(c.xyz);
  f.ground = std::move(c.ground);
  return f;
}

}  // namespace flow4d
