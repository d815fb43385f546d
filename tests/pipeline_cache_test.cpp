// The pipeline cache file: written after pipelines are built and read by the next Context of the device;
// a file of the user's at a chosen path neither read nor replaced; one at flow4d's own default path that is
// not a cache replaced; "off" writes nothing.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "api/runtime_environment.h"
#include "tests/gpu_test.h"
#include "tests/scratch_dir.h"
#include "vk/context.h"
#include "vk/kernel.h"
#include "vk/pipeline_cache.h"

namespace flow4d {
namespace {

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_file(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

// A Context that builds one pipeline (the axpy kernel) and ends, saving its cache.
void build_one_pipeline(const std::string& cache, std::string* header_check_of = nullptr, bool* accepted = nullptr,
                        size_t* loaded = nullptr, const core::RuntimeOptions& runtime = test::runtime()) {
  vk::Context ctx({.validation = true, .pipeline_cache = cache, .runtime = runtime});
  if (loaded) *loaded = ctx.pipeline_cache().loaded_bytes();
  ctx.kernel(shaders::axpy, {64, vk::spec_float(0)});
  if (header_check_of && accepted) *accepted = ctx.pipeline_cache().accepts(*header_check_of);
  EXPECT_EQ(ctx.validation_errors(), 0u);
}

TEST(PipelineCacheTest, WrittenAfterBuildingAndReadNextTime) {
  FLOW4D_REQUIRE_VULKAN();
  test::ScratchDir dir("pipeline_cache");
  const std::string path = (dir.path() / "sub" / "pipelines.bin").string();
  size_t loaded = 1;
  build_one_pipeline(path, nullptr, nullptr, &loaded);
  EXPECT_EQ(loaded, 0u) << "no file yet";
  ASSERT_TRUE(std::filesystem::exists(path)) << "the directory is made and the cache written";
  std::string bytes = read_file(path);
  EXPECT_GE(bytes.size(), 16u + VK_UUID_SIZE) << "at least the header";
  bool accepted = false;
  build_one_pipeline(path, &bytes, &accepted, &loaded);
  EXPECT_TRUE(accepted) << "the header names this device and driver";
  EXPECT_EQ(loaded, bytes.size()) << "the second Context starts from the file";
  std::string other = bytes;
  other[8] ^= 1;  // another vendor
  build_one_pipeline(path, &other, &accepted);
  EXPECT_FALSE(accepted);
}

TEST(PipelineCacheTest, AFileOfTheUsersIsNeitherReadNorReplaced) {
  FLOW4D_REQUIRE_VULKAN();
  test::ScratchDir dir("pipeline_cache_user");
  const std::string path = dir / "notes.txt";
  write_file(path, "not a pipeline cache\n");
  size_t loaded = 1;
  build_one_pipeline(path, nullptr, nullptr, &loaded);
  EXPECT_EQ(loaded, 0u);
  EXPECT_EQ(read_file(path), "not a pipeline cache\n");
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path()), {}), 1) << "no temporary left behind";
}

TEST(PipelineCacheTest, OffWritesNothingAndTheDefaultPathIsFlow4dsOwn) {
  FLOW4D_REQUIRE_VULKAN();
  test::ScratchDir dir("pipeline_cache_default");
  // The API edge reads the cache directory from XDG_CACHE_HOME (else HOME) and FLOW4D_PIPELINE_CACHE.
  const char* old_xdg = std::getenv("XDG_CACHE_HOME");
  const std::string saved_xdg = old_xdg ? old_xdg : "";
  ::setenv("XDG_CACHE_HOME", dir.path().c_str(), 1);
  const char* old_env = std::getenv("FLOW4D_PIPELINE_CACHE");
  const std::string saved_env = old_env ? old_env : "";
  ::unsetenv("FLOW4D_PIPELINE_CACHE");
  const core::RuntimeOptions runtime = api::runtime_options_from_environment();
  if (old_xdg)
    ::setenv("XDG_CACHE_HOME", saved_xdg.c_str(), 1);
  else
    ::unsetenv("XDG_CACHE_HOME");
  if (old_env) ::setenv("FLOW4D_PIPELINE_CACHE", saved_env.c_str(), 1);
  EXPECT_EQ(runtime.cache_dir, (dir.path() / "flow4d").string());
  EXPECT_EQ(runtime.pipeline_cache, "");

  build_one_pipeline("off", nullptr, nullptr, nullptr, runtime);
  EXPECT_FALSE(std::filesystem::exists(dir / "flow4d")) << "'off' keeps the cache in memory";
  std::string default_path;
  {
    vk::Context ctx({.validation = true, .runtime = runtime});
    default_path = ctx.pipeline_cache().path();
  }
  EXPECT_EQ(std::filesystem::path(default_path).parent_path(), dir.path() / "flow4d");
  write_file(default_path, "damaged");
  build_one_pipeline("", nullptr, nullptr, nullptr, runtime);
  const std::string written = read_file(default_path);
  {
    vk::Context ctx({.validation = true, .runtime = runtime});
    EXPECT_TRUE(ctx.pipeline_cache().accepts(written)) << "flow4d's own file was replaced by a cache";
    EXPECT_EQ(ctx.pipeline_cache().loaded_bytes(), written.size());
  }
}

}  // namespace
}  // namespace flow4d
