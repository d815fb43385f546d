#include "formats/h5log.h"
#include "io/output_path.h"

#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <string_view>
#include <type_traits>

#include "flow4d/error.h"
#include "formats/lzf.h"

namespace flow4d::io {

std::vector<std::string> logs_in_directory(const std::string& dir) {
  std::vector<std::string> logs;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.is_regular_file() && e.path().extension() == ".h5") logs.push_back(e.path().string());
  std::sort(logs.begin(), logs.end());
  return logs;
}

std::vector<std::string> expand_log_paths(const std::vector<std::string>& args, const std::string& what) {
  std::vector<std::string> logs;
  for (const std::string& a : args) {
    if (!std::filesystem::is_directory(a)) {
      if (!std::filesystem::exists(a)) throw Error(what + " '" + a + "' does not exist");
      logs.push_back(a);
      continue;
    }
    const std::vector<std::string> found = logs_in_directory(a);
    if (found.empty()) throw Error(what + " directory '" + a + "' holds no .h5 log");
    logs.insert(logs.end(), found.begin(), found.end());
  }
  return logs;
}

namespace {

// Called before a thread's first HDF5 call here. HDF5 prints its error stack (HDF5-DIAG) on stderr by
// default, and every HDF5 failure already becomes a flow4d::Error with a message, so printing is turned
// off. The library keeps that setting per thread (a thread-safe build: a Python thread pool, a caller's
// worker), hence thread_local, not once per process. Also makes h5py's LZF filter readable.
void use_hdf5() {
  thread_local const bool quiet = H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr) >= 0;
  (void)quiet;
  register_lzf_hdf5_filter();
}

struct Handle {  // closes any HDF5 id with the matching function
  hid_t id = -1;
  herr_t (*close)(hid_t) = nullptr;
  Handle(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
  ~Handle() {
    if (id >= 0 && close) close(id);
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
};

// Timestamps by value: leading zeros do not count ("0100" is 100, before "999").
std::string_view significant(const std::string& s) {
  const size_t first = s.find_first_not_of('0');
  return first == std::string::npos ? std::string_view("0") : std::string_view(s).substr(first);
}
bool numeric_less(const std::string& a, const std::string& b) {
  const std::string_view x = significant(a), y = significant(b);
  if (x.size() != y.size()) return x.size() < y.size();
  return x < y;
}

// The most bytes any dataset of the file holding `object` may declare.
uint64_t file_limit(hid_t object) {
  Handle file(H5Iget_file_id(object), H5Fclose);
  hsize_t size = 0;
  if (file.id < 0 || H5Fget_filesize(file.id, &size) < 0) return uint64_t(1) << 32;
  return std::min<uint64_t>(uint64_t(size) * 64 + (1 << 20), uint64_t(1) << 34);
}

// Why H5Dread failed, as far as the file tells: a compression filter this HDF5 cannot apply (blosc, say,
// or LZF where registering failed), one that failed on the data, or else the type (`expected`, in words).
std::string why_unreadable(hid_t ds, const std::string& expected) {
  Handle dcpl(H5Dget_create_plist(ds), H5Pclose);
  const int filters = dcpl.id >= 0 ? H5Pget_nfilters(dcpl.id) : 0;
  std::string used;
  for (int i = 0; i < filters; ++i) {
    unsigned flags = 0, config = 0;
    size_t values = 0;
    char name[64] = "";
    const H5Z_filter_t id = H5Pget_filter2(dcpl.id, unsigned(i), &flags, &values, nullptr, sizeof name, name, &config);
    if (id == H5Z_FILTER_SHUFFLE || id == H5Z_FILTER_FLETCHER32) continue;  // reorders or checks, never the cause
    const std::string filter = "HDF5 filter " + std::to_string(id) + (*name ? std::string(" (") + name + ")" : "");
    if (H5Zfilter_avail(id) <= 0)
      return "it is compressed with " + filter + ", which this build cannot decompress; rewrite the log without " +
             "compression (h5repack -f NONE in.h5 out.h5) or with gzip (h5repack -f GZIP=4 in.h5 out.h5)";
    used += (used.empty() ? "" : ", ") + filter;
  }
  if (!used.empty()) return "its compressed data (" + used + ") does not decompress: the file is corrupt or truncated";
  static const char* const classes[] = {
      "integers",    "floats",    "times",      "strings",     "bit fields",
      "opaque data", "compounds", "references", "enum values", "variable-length sequences",
      "arrays"};
  Handle type(H5Dget_type(ds), H5Tclose);
  const H5T_class_t c = type.id >= 0 ? H5Tget_class(type.id) : H5T_NO_CLASS;
  const std::string held = c >= 0 && size_t(c) < std::size(classes) ? classes[c] : "values";
  return "it holds " + held + " that do not convert to " + expected;
}

// Reads a whole dataset as `mem_type`, checking its shape against `dims` (0 = any).
template <class T>
bool read_dataset(hid_t group, const char* name, hid_t mem_type, std::vector<T>& out, std::vector<hsize_t> want,
                  bool required, const std::string& where) {
  if (H5Lexists(group, name, H5P_DEFAULT) <= 0) {
    if (required) throw Error(where + ": dataset '" + name + "' is missing");
    return false;
  }
  Handle ds(H5Dopen2(group, name, H5P_DEFAULT), H5Dclose);
  if (ds.id < 0) throw Error(where + ": cannot open dataset '" + name + "'");
  Handle space(H5Dget_space(ds.id), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.id);
  std::vector<hsize_t> dims(std::max(rank, 0));
  H5Sget_simple_extent_dims(space.id, dims.data(), nullptr);
  bool ok = dims.size() == want.size();
  for (size_t i = 0; ok && i < dims.size(); ++i) ok = want[i] == 0 || dims[i] == want[i];
  if (!ok) {
    std::string got;
    for (hsize_t d : dims) got += (got.empty() ? "" : " x ") + std::to_string(d);
    throw Error(where + ": dataset '" + name + "' has shape [" + got + "]");
  }
  hsize_t count = 1;
  for (hsize_t d : dims) {
    if (d && count > (hsize_t(1) << 40) / d)
      throw Error(where + ": dataset '" + name + "' declares an impossible size");
    count *= d;
  }
  // What a dataset declares is checked before it is allocated: even compressed, a dataset does not hold
  // more than 64 times the whole file (a corrupt or hostile header would otherwise take gigabytes).
  const uint64_t bytes = uint64_t(count) * sizeof(T);
  if (bytes > file_limit(group)) {
    throw Error(where + ": dataset '" + name + "' declares " + std::to_string(count) + " values (" +
                std::to_string(bytes >> 20) + " MiB), more than the file could hold; it is corrupt or truncated");
  }
  out.resize(count);
  if (count && H5Dread(ds.id, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0)
    throw Error(where + ": cannot read dataset '" + name + "': " +
                why_unreadable(
                    ds.id, std::is_floating_point_v<T> ? "floats" : std::to_string(8 * sizeof(T)) + "-bit integers"));
  return true;
}

// A boolean mask as h5py writes it (an int8 enum), or as plain 8-bit integers from other writers.
bool read_mask(hid_t group, const char* name, std::vector<uint8_t>& out, hsize_t n, const std::string& where);

herr_t collect_name(hid_t, const char* name, const H5L_info_t*, void* data) {
  static_cast<std::vector<std::string>*>(data)->push_back(name);
  return 0;
}

// h5py's bool: an int8 enum FALSE = 0, TRUE = 1. Reading into uint8 converts it.
hid_t bool_type() {
  hid_t t = H5Tenum_create(H5T_NATIVE_INT8);
  int8_t v = 0;
  H5Tenum_insert(t, "FALSE", &v);
  v = 1;
  H5Tenum_insert(t, "TRUE", &v);
  return t;
}

bool read_mask(hid_t group, const char* name, std::vector<uint8_t>& out, hsize_t n, const std::string& where) {
  if (H5Lexists(group, name, H5P_DEFAULT) <= 0) return false;
  Handle ds(H5Dopen2(group, name, H5P_DEFAULT), H5Dclose);
  Handle type(H5Dget_type(ds.id), H5Tclose);
  const bool is_enum = H5Tget_class(type.id) == H5T_ENUM;
  Handle b(bool_type(), H5Tclose);
  return read_dataset(group, name, is_enum ? b.id : H5T_NATIVE_UINT8, out, {n}, false, where);
}

}  // namespace

LogReader::LogReader(const std::string& path) : path_(path) {
  use_hdf5();
  if (!std::filesystem::exists(path)) throw Error("input log '" + path + "' does not exist");
  if (H5Fis_hdf5(path.c_str()) <= 0) throw Error("input log '" + path + "' is not an HDF5 file");
  file_ = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (file_ < 0) throw Error("cannot open '" + path + "'");
  std::vector<std::string> names;
  H5Literate(file_, H5_INDEX_NAME, H5_ITER_NATIVE, nullptr, collect_name, &names);
  // A frame is a group named by a decimal timestamp; other names, and datasets with such names, are not.
  for (auto& n : names) {
    const bool digits = !n.empty() && std::all_of(n.begin(), n.end(), [](unsigned char c) { return std::isdigit(c); });
    if (!digits) continue;
    Handle g(H5Gopen2(file_, n.c_str(), H5P_DEFAULT), H5Gclose);
    if (g.id >= 0) frames_.push_back(n);
  }
  std::sort(frames_.begin(), frames_.end(), numeric_less);
  for (size_t i = 1; i < frames_.size(); ++i)
    if (!numeric_less(frames_[i - 1], frames_[i]))
      throw Error("input log '" + path + "' has two frames with the same timestamp: '" + frames_[i - 1] + "' and '" +
                  frames_[i] + "'");
  if (frames_.empty()) throw Error("input log '" + path + "' has no frame groups (groups named by timestamp)");
}

LogReader::~LogReader() {
  if (file_ >= 0) H5Fclose(file_);
}

FrameData LogReader::read(size_t index, bool with_truth) const {
  use_hdf5();  // this thread may not be the one that opened the log
  if (index >= frames_.size()) throw Error("frame index " + std::to_string(index) + " is past the end of the log");
  FrameData f;
  f.timestamp = frames_[index];
  const std::string where = path_ + " frame " + f.timestamp;
  Handle g(H5Gopen2(file_, f.timestamp.c_str(), H5P_DEFAULT), H5Gclose);
  if (g.id < 0) throw Error(where + ": cannot open the group");
  read_dataset(g.id, "lidar", H5T_NATIVE_FLOAT, f.lidar, {0, 3}, true, where);
  const hsize_t n = f.lidar.size() / 3;
  read_mask(g.id, "ground_mask", f.ground_mask, n, where);
  std::vector<float> pose;
  read_dataset(g.id, "pose", H5T_NATIVE_FLOAT, pose, {4, 4}, true, where);
  std::copy(pose.begin(), pose.end(), f.pose.begin());
  if (with_truth) {
    read_dataset(g.id, "flow", H5T_NATIVE_FLOAT, f.flow, {n, 3}, false, where);
    read_mask(g.id, "flow_is_valid", f.flow_is_valid, n, where);
    read_dataset(g.id, "flow_category_indices", H5T_NATIVE_UINT8, f.flow_category_indices, {n}, false, where);
    read_mask(g.id, "eval_mask", f.eval_mask, n, where);
    read_dataset(g.id, "flow_instance_id", H5T_NATIVE_INT32, f.instance, {n}, false, where);
  }
  return f;
}

int64_t create_memory_file(const std::string& name) {
  use_hdf5();
  // HDF5's core driver without a backing store: the file lives in memory until save_memory_file() writes
  // its image with checked I/O. HDF5 itself never writes to disk, so a full disk is an error we see and
  // report, not a flush that fails inside HDF5 (and crashes it at exit).
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  H5Pset_fapl_core(fapl.id, 16 << 20, 0);
  const hid_t file = H5Fcreate(name.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.id);
  if (file < 0) throw Error("cannot create HDF5 file '" + name + "' in memory");
  return file;
}

void save_memory_file(int64_t file, const std::string& path, Existing existing) {
  std::string image;
  const bool ok = H5Fflush(file, H5F_SCOPE_GLOBAL) >= 0 && [&] {
    const ssize_t size = H5Fget_file_image(file, nullptr, 0);
    if (size < 0) return false;
    image.resize(size_t(size));
    return H5Fget_file_image(file, image.data(), size_t(size)) == size;
  }();
  H5Fclose(file);
  if (!ok) throw Error("cannot serialise the HDF5 file for '" + path + "'");
  write_file_atomically(path, image, existing);
}

FlowWriter::FlowWriter(const std::string& path, bool force, const Inputs& inputs) : path_(path), force_(force) {
  check_output_path(path, force, inputs);
  file_ = create_memory_file(path);
}

FlowWriter::~FlowWriter() {
  if (file_ >= 0) H5Fclose(file_);  // in memory only: nothing to remove
}

void FlowWriter::commit() {
  if (file_ < 0) return;
  const hid_t file = file_;
  file_ = -1;
  save_memory_file(file, path_, existing_for(force_));
}

// Creation properties without modification times, so the same flow gives the same file, byte for byte.
static hid_t untimed(hid_t property_class) {
  const hid_t p = H5Pcreate(property_class);
  H5Pset_obj_track_times(p, 0);
  return p;
}

void FlowWriter::write(const std::string& timestamp, const std::vector<float>& flow,
                       const std::vector<uint8_t>& is_dynamic) {
  Handle gcpl(untimed(H5P_GROUP_CREATE), H5Pclose), dcpl(untimed(H5P_DATASET_CREATE), H5Pclose);
  Handle g(H5Gcreate2(file_, timestamp.c_str(), H5P_DEFAULT, gcpl.id, H5P_DEFAULT), H5Gclose);
  if (g.id < 0) throw Error("cannot create group " + timestamp + " in '" + path_ + "'");
  const hsize_t n = is_dynamic.size();
  const hsize_t dims[2] = {n, 3};
  {
    Handle space(H5Screate_simple(2, dims, nullptr), H5Sclose);
    Handle ds(H5Dcreate2(g.id, "flow", H5T_IEEE_F32LE, space.id, H5P_DEFAULT, dcpl.id, H5P_DEFAULT), H5Dclose);
    if (ds.id < 0 || (n && H5Dwrite(ds.id, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, flow.data()) < 0))
      throw Error("cannot write flow of frame " + timestamp);
  }
  Handle b(bool_type(), H5Tclose);
  Handle space(H5Screate_simple(1, dims, nullptr), H5Sclose);
  Handle ds(H5Dcreate2(g.id, "is_dynamic", b.id, space.id, H5P_DEFAULT, dcpl.id, H5P_DEFAULT), H5Dclose);
  if (ds.id < 0 || (n && H5Dwrite(ds.id, b.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, is_dynamic.data()) < 0))
    throw Error("cannot write is_dynamic of frame " + timestamp);
}

FlowFrame read_flow(const std::string& path, const std::string& timestamp, const std::string& result) {
  use_hdf5();
  Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (file.id < 0) throw Error("cannot open '" + path + "'");
  const std::string where = path + " frame " + timestamp;
  if (H5Lexists(file.id, timestamp.c_str(), H5P_DEFAULT) <= 0) throw Error(where + ": no such group");
  Handle g(H5Gopen2(file.id, timestamp.c_str(), H5P_DEFAULT), H5Gclose);
  FlowFrame f;
  if (!result.empty()) {
    if (H5Lexists(g.id, result.c_str(), H5P_DEFAULT) <= 0) throw Error(where + ": no result dataset '" + result + "'");
    read_dataset(g.id, result.c_str(), H5T_NATIVE_FLOAT, f.flow, {0, 3}, true, where);
    return f;
  }
  if (H5Lexists(g.id, "lidar", H5P_DEFAULT) > 0 && H5Lexists(g.id, "is_dynamic", H5P_DEFAULT) <= 0)
    throw Error(where + ": this is a log, not a flow file; name its result dataset (--result NAME)");
  read_dataset(g.id, "flow", H5T_NATIVE_FLOAT, f.flow, {0, 3}, true, where);
  if (!read_mask(g.id, "is_dynamic", f.is_dynamic, f.flow.size() / 3, where))
    throw Error(where + ": dataset 'is_dynamic' is missing");
  return f;
}

bool has_dataset(const std::string& path, const std::string& timestamp, const std::string& name) {
  use_hdf5();
  Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (file.id < 0) throw Error("cannot open '" + path + "'");
  if (H5Lexists(file.id, timestamp.c_str(), H5P_DEFAULT) <= 0) return false;
  Handle g(H5Gopen2(file.id, timestamp.c_str(), H5P_DEFAULT), H5Gclose);
  return H5Lexists(g.id, name.c_str(), H5P_DEFAULT) > 0;
}

std::vector<model::LogFrame> model_frames(std::span<const FrameData> frames) {
  std::vector<model::LogFrame> out;
  out.reserve(frames.size());
  for (const FrameData& f : frames) out.push_back({f.lidar, f.ground_mask, f.pose});
  return out;
}

}  // namespace flow4d::io
