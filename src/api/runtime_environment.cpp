#include "api/runtime_environment.h"

#include <cstdlib>
#include <filesystem>

#include "cpu/row_gemm.h"

namespace flow4d::api {

namespace {

std::string variable(const char* name) {
  const char* v = std::getenv(name);
  return v ? v : "";
}

bool flag(const char* name) {
  const std::string v = variable(name);
  return !v.empty() && v != "0";
}

std::string cache_dir() {
  std::filesystem::path dir;
  if (const std::string x = variable("XDG_CACHE_HOME"); !x.empty())
    dir = x;
  else if (const std::string h = variable("HOME"); !h.empty())
    dir = std::filesystem::path(h) / ".cache";
  else
    dir = std::filesystem::temp_directory_path();
  return (dir / "flow4d").string();
}

// The variables taken as they are written, each into its field (checked where it is used).
struct Verbatim {
  const char* name;
  std::string core::RuntimeOptions::*field;
};
using R = core::RuntimeOptions;
const Verbatim kVerbatim[] = {
    {"FLOW4D_DEVICE", &R::device},
    {"FLOW4D_MAX_STORAGE_RANGE", &R::max_storage_range},
    {"FLOW4D_GPU_TIMEOUT_S", &R::gpu_timeout_s},
    {"FLOW4D_PIPELINE_CACHE", &R::pipeline_cache},
    {"FLOW4D_TUNING", &R::tuning},
    {"FLOW4D_CONV_VARIANT", &R::conv_variant},
    {"FLOW4D_CONV_TERMS", &R::conv_terms},
    {"FLOW4D_CONV_ORDER", &R::conv_order},
    {"FLOW4D_CONV_GROUPS", &R::conv_groups},
    {"FLOW4D_GUESS_SIZES", &R::guess_sizes},
    {"FLOW4D_REUSE_COMMANDS", &R::reuse_commands},
    {"FLOW4D_CPU_KERNELS", &R::cpu_kernels},
    {"FLOW4D_WEIGHTS_DIR", &R::weights_dir},
    {"FLOW4D_NODE", &R::node},
    {"FLOW4D_ARROW_DIR", &R::arrow_dir},
};

}  // namespace

core::RuntimeOptions runtime_options_from_environment() {
  core::RuntimeOptions o;
  for (const Verbatim& v : kVerbatim) o.*v.field = variable(v.name);
  o.validation = flag("FLOW4D_VALIDATION");
  o.poison_buffers = flag("FLOW4D_POISON_BUFFERS");
  o.cache_dir = cache_dir();
  o.malloc_tuned_by_user = variable("GLIBC_TUNABLES").find("glibc.malloc.") != std::string::npos;
  cpu::configure({cpu::kernels_from_name(o.cpu_kernels), !o.malloc_tuned_by_user});
  return o;
}

}  // namespace flow4d::api
