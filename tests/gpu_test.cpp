#include "tests/gpu_test.h"

#include <cstdlib>
#include <cstring>

#include "api/runtime_environment.h"
#include "flow4d/error.h"

namespace flow4d::test {

const core::RuntimeOptions& runtime() {
  static const core::RuntimeOptions options = api::runtime_options_from_environment();
  return options;
}

namespace {
// Read before any test runs, so that the CPU executor's kernels are the environment's in every test.
[[maybe_unused]] const bool runtime_read = (runtime(), true);
}  // namespace

vk::Context* shared_context(std::string* why) {
  static std::unique_ptr<vk::Context> ctx;
  static std::string failure;
  static bool tried = false;
  if (!tried) {
    tried = true;
    try {
      ctx = std::make_unique<vk::Context>(
          vk::ContextOptions{.validation = true, .poison_buffers = true, .runtime = runtime()});
    } catch (const Error& e) {
      failure = e.what();
    }
  }
  if (!ctx && why) *why = failure;
  return ctx.get();
}

bool device_required() {
  const char* v = std::getenv("FLOW4D_REQUIRE_DEVICE");
  return v && std::strcmp(v, "1") == 0;
}

void GpuTest::SetUp() {
  std::string why;
  ctx_ = shared_context(&why);
  if (!ctx_) {
    if (device_required()) FAIL() << "no Vulkan device: " << why;
    GTEST_SKIP() << "no Vulkan device (hardware missing): " << why;
  }
  errors_before_ = ctx_->validation_errors();
  warnings_before_ = ctx_->validation_warnings();
}

void GpuTest::TearDown() {
  if (!ctx_) return;
  EXPECT_EQ(ctx_->validation_errors(), errors_before_) << "Vulkan validation errors during this test (see stderr)";
  EXPECT_EQ(ctx_->validation_warnings(), warnings_before_)
      << "Vulkan validation warnings during this test (see stderr)";
}

}  // namespace flow4d::test
