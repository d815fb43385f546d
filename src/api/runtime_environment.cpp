#include "api/runtime_environment.h"

#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "cpu/heap_reuse.h"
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

}  // namespace

core::RuntimeOptions runtime_options_from_environment() {
  core::RuntimeOptions o;
  o.device = variable("FLOW4D_DEVICE");
  o.validation = flag("FLOW4D_VALIDATION");
  o.poison_buffers = flag("FLOW4D_POISON_BUFFERS");
  o.max_storage_range = variable("FLOW4D_MAX_STORAGE_RANGE");
  o.gpu_timeout_s = variable("FLOW4D_GPU_TIMEOUT_S");
  o.pipeline_cache = variable("FLOW4D_PIPELINE_CACHE");
  o.cache_dir = cache_dir();
  o.tuning = variable("FLOW4D_TUNING");
  o.conv_variant = variable("FLOW4D_CONV_VARIANT");
  o.conv_terms = variable("FLOW4D_CONV_TERMS");
  o.conv_order = variable("FLOW4D_CONV_ORDER");
  o.conv_groups = variable("FLOW4D_CONV_GROUPS");
  o.guess_sizes = variable("FLOW4D_GUESS_SIZES");
  o.reuse_commands = variable("FLOW4D_REUSE_COMMANDS");
  o.cpu_kernels = variable("FLOW4D_CPU_KERNELS");
  o.weights_dir = variable("FLOW4D_WEIGHTS_DIR");
  o.node = variable("FLOW4D_NODE");
  o.arrow_dir = variable("FLOW4D_ARROW_DIR");
  o.malloc_tuned_by_user = variable("GLIBC_TUNABLES").find("glibc.malloc.") != std::string::npos;
  cpu::configure({cpu::kernels_from_name(o.cpu_kernels), !o.malloc_tuned_by_user});
  return o;
}

}  // namespace flow4d::api
