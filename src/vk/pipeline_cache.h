#pragma once
// A VkPipelineCache kept in a file between runs, so a driver that caches compiled pipelines (most discrete
// GPUs' drivers; Mesa has its own disk cache besides) skips recompiling on the next start. The file holds the
// driver's bytes unchanged; it is read only when its header names this device, driver build
// (pipelineCacheUUID) and layout, since a driver need not survive another's data. It is written atomically,
// and only when pipelines were built that were not in it. A file at a path the user chose that is not this
// device's cache is left alone (and said so): it may be something of theirs. One at the default path,
// which is flow4d's own, is replaced.
#include <volk.h>

#include <string>

#include "core/runtime_options.h"

namespace flow4d::vk {

// Where the cache of this device goes: ContextOptions::pipeline_cache, else FLOW4D_PIPELINE_CACHE, else
// pipelines-<hash of vendor, device and pipelineCacheUUID>.bin in io::cache_directory(runtime). "off" (either
// way) keeps the cache in memory only (path empty); the empty string means "not chosen".
struct PipelineCachePath {
  std::string path;
  bool chosen = false;  // by the caller or the environment, not the default
};
PipelineCachePath pipeline_cache_path(const std::string& chosen, const VkPhysicalDeviceProperties& props,
                                      const core::RuntimeOptions& runtime);

class PipelineCache {
 public:
  PipelineCache(VkDevice device, const VkPhysicalDeviceProperties& props, PipelineCachePath where);
  ~PipelineCache();  // saves (see save())
  PipelineCache(const PipelineCache&) = delete;
  PipelineCache& operator=(const PipelineCache&) = delete;

  VkPipelineCache handle() const { return cache_; }
  const std::string& path() const { return path_; }      // empty: in memory only
  size_t loaded_bytes() const { return loaded_bytes_; }  // of the file, 0 when none was usable
  // Whether `bytes` start with a pipeline cache header (version one) of this device and driver build.
  bool accepts(const std::string& bytes) const;
  void note_pipeline_built() { changed_ = true; }
  // Writes the driver's current data if pipelines were built since the file was read and the path may be
  // written. Never throws: a cache that cannot be written costs only time, so it warns on stderr.
  void save();

 private:
  void load(bool chosen);
  VkDevice device_;
  std::string header_;  // the header this device's cache data starts with
  uint64_t loaded_hash_ = 0;
  VkPipelineCache cache_ = VK_NULL_HANDLE;
  std::string path_;
  size_t loaded_bytes_ = 0;
  bool changed_ = false;
  bool may_write_ = true;
};

}  // namespace flow4d::vk
