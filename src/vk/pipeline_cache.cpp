#include "vk/pipeline_cache.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "flow4d/error.h"
#include "io/cache_dir.h"
#include "io/output_path.h"
#include "vk/check.h"

namespace flow4d::vk {

namespace {

// VkPipelineCacheHeaderVersionOne: length, version, vendorID, deviceID, pipelineCacheUUID.
constexpr size_t kHeaderBytes = 16 + VK_UUID_SIZE;

std::string header_of(const VkPhysicalDeviceProperties& props) {
  const uint32_t words[4] = {uint32_t(kHeaderBytes), VK_PIPELINE_CACHE_HEADER_VERSION_ONE, props.vendorID,
                             props.deviceID};
  std::string h(reinterpret_cast<const char*>(words), sizeof words);
  h.append(reinterpret_cast<const char*>(props.pipelineCacheUUID), VK_UUID_SIZE);
  return h;
}

std::string read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

PipelineCachePath pipeline_cache_path(const std::string& chosen, const VkPhysicalDeviceProperties& props,
                                      const core::RuntimeOptions& runtime) {
  const std::string& path = chosen;
  if (path == "off") return {{}, true};
  if (!path.empty()) return {path, true};
  std::string id = std::to_string(props.vendorID) + ":" + std::to_string(props.deviceID) + ":";
  id.append(reinterpret_cast<const char*>(props.pipelineCacheUUID), VK_UUID_SIZE);
  char name[64];
  std::snprintf(name, sizeof name, "pipelines-%016llx.bin", static_cast<unsigned long long>(io::fnv1a(id)));
  return {(std::filesystem::path(io::cache_directory(runtime)) / name).string(), false};
}

bool PipelineCache::accepts(const std::string& bytes) const { return bytes.compare(0, header_.size(), header_) == 0; }

PipelineCache::PipelineCache(VkDevice device, const VkPhysicalDeviceProperties& props, PipelineCachePath where)
    : device_(device), header_(header_of(props)), path_(std::move(where.path)) {
  load(where.chosen);
}

void PipelineCache::load(bool chosen) {
  std::string bytes;
  std::error_code ec;
  if (!path_.empty() && std::filesystem::exists(path_, ec)) {
    bytes = read_all(path_);
    if (!accepts(bytes)) {
      if (chosen)
        std::fprintf(stderr,
                     "flow4d: '%s' is not a pipeline cache of this device and driver; not reading or replacing it\n",
                     path_.c_str());
      bytes.clear();
      may_write_ = !chosen;
    }
  }
  VkPipelineCacheCreateInfo info{VK_STRUCTURE_TYPE_PIPELINE_CACHE_CREATE_INFO};
  info.initialDataSize = bytes.size();
  info.pInitialData = bytes.empty() ? nullptr : bytes.data();
  FLOW4D_VK(vkCreatePipelineCache(device_, &info, nullptr, &cache_));
  loaded_bytes_ = bytes.size();
  loaded_hash_ = io::fnv1a(bytes);
}

void PipelineCache::save() {
  if (!changed_ || !may_write_ || path_.empty()) return;
  try {
    size_t size = 0;
    FLOW4D_VK(vkGetPipelineCacheData(device_, cache_, &size, nullptr));
    std::string bytes(size, '\0');
    FLOW4D_VK(vkGetPipelineCacheData(device_, cache_, &size, bytes.data()));
    bytes.resize(size);
    changed_ = false;
    if (bytes.size() == loaded_bytes_ && io::fnv1a(bytes) == loaded_hash_) return;  // e.g. a driver that keeps nothing
    const std::filesystem::path p(path_);
    if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
    io::write_file_atomically(path_, bytes, io::Existing::replace);  // our cache
    loaded_bytes_ = bytes.size();
    loaded_hash_ = io::fnv1a(bytes);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "flow4d: the pipeline cache was not saved (the next start compiles again): %s\n", e.what());
    may_write_ = false;
  }
}

PipelineCache::~PipelineCache() {
  save();
  if (cache_) vkDestroyPipelineCache(device_, cache_, nullptr);
}

}  // namespace flow4d::vk
