#include "formats/log_results.h"

#include <hdf5.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "flow4d/error.h"
#include "formats/h5log.h"
#include "io/output_path.h"

namespace flow4d::io {

namespace {

bool is_valid_name(const std::string& name) {
  static const char* const reserved[] = {
      "lidar",      "ground_mask",      "pose",     "flow",     "flow_is_valid", "flow_category_indices",
      "ego_motion", "flow_instance_id", "lidar_id", "lidar_dt", "eval_mask"};
  if (name.empty() || name.find('/') != std::string::npos || name == "." || name == "..") return false;
  for (const char* r : reserved)
    if (name == r) return false;
  return true;
}

// The number of rows of dataset `name` in group `g` (-1 if absent).
int64_t rows_of(hid_t g, const char* name) {
  if (H5Lexists(g, name, H5P_DEFAULT) <= 0) return -1;
  const hid_t ds = H5Dopen2(g, name, H5P_DEFAULT);
  const hid_t space = ds >= 0 ? H5Dget_space(ds) : -1;
  hsize_t dims[2] = {0, 0};
  const int rank = space >= 0 ? H5Sget_simple_extent_dims(space, dims, nullptr) : -1;
  if (space >= 0) H5Sclose(space);
  if (ds >= 0) H5Dclose(ds);
  return rank >= 1 ? int64_t(dims[0]) : -1;
}

}  // namespace

namespace {

// In place, the log is replaced whole (a new inode): refuse what that would break.
void check_in_place(const std::string& log) {
  struct stat st {};
  if (::stat(log.c_str(), &st) != 0) throw Error("log '" + log + "' does not exist");
  if (st.st_nlink > 1)
    throw Error("log '" + log + "' has " + std::to_string(st.st_nlink) +
                " hard links; --in-place would replace this name only and the others would keep the old log: "
                "write a copy with --output instead");
  check_writable_beside(std::filesystem::canonical(log).string());
}

}  // namespace

LogResultWriter::LogResultWriter(const std::string& log, const std::string& out, const std::string& name, bool in_place,
                                 bool force, Inputs inputs)
    : log_(log), out_(in_place ? log : out), name_(name), force_(force), in_place_(in_place) {
  if (!is_valid_name(name))
    throw Error("'" + name +
                "' cannot name an in-log result: it is empty, has a '/', or is one of the log's own datasets");
  if (!std::filesystem::exists(log)) throw Error("log '" + log + "' does not exist");
  if (in_place) {
    check_in_place(log);  // the log is this run's input by design
  } else {
    inputs.add(log);
    check_output_path(out_, force, inputs);
  }
  LogReader check(log);  // an OpenSceneFlow log, or a clear error
  // The file's bytes as an in-memory image (the core driver, no backing store): HDF5 never writes to the
  // log, and the image opens read-write even while the log is open for reading elsewhere (the frames being
  // predicted come from it), which HDF5 refuses for the file itself.
  std::ifstream in(log, std::ios::binary);
  const std::string image((std::istreambuf_iterator<char>(in)), {});
  if (!in.good() && !in.eof()) throw Error("cannot read '" + log + "'");
  const hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_fapl_core(fapl, 16 << 20, 0);
  H5Pset_file_image(fapl, const_cast<char*>(image.data()), image.size());  // HDF5 copies it
  file_ = H5Fopen((log + " (in memory)").c_str(), H5F_ACC_RDWR, fapl);
  H5Pclose(fapl);
  if (file_ < 0) throw Error("cannot read '" + log + "' into memory");
}

LogResultWriter::~LogResultWriter() {
  if (file_ >= 0) H5Fclose(file_);  // in memory only: the log and the output are untouched
}

void LogResultWriter::write(const std::string& timestamp, const std::vector<float>& flow) {
  const std::string where = log_ + " frame " + timestamp;
  const hid_t g = H5Gopen2(file_, timestamp.c_str(), H5P_DEFAULT);
  if (g < 0) throw Error(where + ": no such frame");
  auto fail = [&](const std::string& why) {
    H5Gclose(g);
    throw Error(where + ": " + why);
  };
  const int64_t points = rows_of(g, "lidar");
  if (points < 0 || uint64_t(points) * 3 != flow.size())
    fail("the flow has " + std::to_string(flow.size() / 3) + " rows, the frame " + std::to_string(points) + " points");
  if (H5Lexists(g, name_.c_str(), H5P_DEFAULT) > 0) {
    if (!force_) fail("already holds a result '" + name_ + "'; pass --force to replace it");
    if (H5Ldelete(g, name_.c_str(), H5P_DEFAULT) < 0) fail("cannot replace the result '" + name_ + "'");
  }
  const hsize_t dims[2] = {hsize_t(points), 3};
  const hid_t space = H5Screate_simple(2, dims, nullptr);
  const hid_t ds = H5Dcreate2(g, name_.c_str(), H5T_IEEE_F32LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  const bool ok =
      ds >= 0 && (points == 0 || H5Dwrite(ds, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, flow.data()) >= 0);
  if (ds >= 0) H5Dclose(ds);
  H5Sclose(space);
  if (!ok) fail("cannot write the result '" + name_ + "'");
  H5Gclose(g);
}

void LogResultWriter::commit() {
  if (file_ < 0) return;
  const int64_t file = file_;
  file_ = -1;
  // In place replaces the log (through a symlink, the file it names); a copy replaces only with --force.
  save_memory_file(file, out_, in_place_ || force_ ? Existing::replace : Existing::refuse);
}

}  // namespace flow4d::io
