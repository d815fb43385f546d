#pragma once
// Shared set-up for tests that run on a Vulkan device: one validated Context for the whole suite, and a
// fixture that fails any test during which the validation layer reported an error or a warning.
#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "vk/context.h"

namespace flow4d::test {

// The suite's Context (validation on), or nullptr with `why` set when no device could be opened.
vk::Context* shared_context(std::string* why = nullptr);

// The environment's runtime options, read once for the test binary as the API edge reads them (which also
// applies FLOW4D_CPU_KERNELS to the CPU executor, as the ctest cpu_executor_eigen_kernels asks).
const core::RuntimeOptions& runtime();

// For the scope: `ctx`'s runtime options with `change` applied (a test of one switch), then restored.
class RuntimeSwitch {
 public:
  template <class Change>
  RuntimeSwitch(vk::Context& ctx, Change change) : ctx_(ctx), before_(ctx.runtime()) {
    core::RuntimeOptions o = before_;
    change(o);
    ctx.set_runtime(o);
  }
  ~RuntimeSwitch() { ctx_.set_runtime(before_); }
  RuntimeSwitch(const RuntimeSwitch&) = delete;
  RuntimeSwitch& operator=(const RuntimeSwitch&) = delete;

 private:
  vk::Context& ctx_;
  core::RuntimeOptions before_;
};

// True when a missing device must fail the suite instead of skipping (FLOW4D_REQUIRE_DEVICE=1, set by CI).
bool device_required();

class GpuTest : public ::testing::Test {
 protected:
  void SetUp() override;
  void TearDown() override;
  vk::Context& ctx() { return *ctx_; }

 private:
  vk::Context* ctx_ = nullptr;
  uint64_t errors_before_ = 0, warnings_before_ = 0;
};

// Skips (or fails, where a device is required) when no Vulkan device exists; use in tests that make
// their own Context.
#define FLOW4D_REQUIRE_VULKAN()                                                      \
  do {                                                                               \
    std::string why_;                                                                \
    if (!::flow4d::test::shared_context(&why_)) {                                    \
      if (::flow4d::test::device_required()) FAIL() << "no Vulkan device: " << why_; \
      GTEST_SKIP() << "no Vulkan device (hardware missing): " << why_;               \
    }                                                                                \
  } while (0)

}  // namespace flow4d::test
