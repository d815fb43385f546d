// `flow4d selftest`'s checks, on the test device: every op family agrees with host_ref, and the command
// reports it the way a user reads it.
#include <gtest/gtest.h>

#include <cstdio>
#include <set>
#include <string>
#include <sys/wait.h>

#include "check/device_check.h"
#include "tests/gpu_test.h"

namespace flow4d {
namespace {

class DeviceCheckTest : public test::GpuTest {};

TEST_F(DeviceCheckTest, EveryOpFamilyPassesOnThisDevice) {
  const auto results = check::run_device_checks(ctx(), {.seed = 3});
  std::set<std::string> families;
  bool replay_checked = false;
  for (const auto& r : results) {
    EXPECT_TRUE(r.pass) << r.op << " on " << r.size << ": " << r.measure;
    families.insert(r.op.substr(0, r.op.find(' ')));
    replay_checked |= r.op.find("replayed") != std::string::npos;
  }
  EXPECT_TRUE(replay_checked) << "no check of a replayed command buffer";
  for (const char* f : {"warp", "hash", "kernel", "pooling", "inverse", "sparse", "conv", "linear", "Flow4D,"})
    EXPECT_TRUE(families.count(f)) << "no check of " << f;
}

TEST_F(DeviceCheckTest, CommandPrintsOneLinePerCheckAndPasses) {
  const std::string cmd = std::string(FLOW4D_CLI_PATH) + " selftest --seed 2 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[512];
  int ok_lines = 0;
  while (fgets(buf, sizeof buf, p)) {
    out += buf;
    ok_lines += std::string(buf).rfind("  ok ", 0) == 0;
  }
  const int st = pclose(p);
  ASSERT_TRUE(WIFEXITED(st));
  EXPECT_EQ(WEXITSTATUS(st), 0) << out;
  EXPECT_NE(out.find("selftest: PASS (0 of"), std::string::npos) << out;
  EXPECT_GE(ok_lines, 14) << out;
}

}  // namespace
}  // namespace flow4d
