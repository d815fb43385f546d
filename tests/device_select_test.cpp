// Device choice (by rank, index, name) on made-up device lists, on the real machine, and the error a user
// sees when there is no Vulkan driver at all.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <string>

#include "flow4d/device.h"
#include "flow4d/error.h"
#include "tests/gpu_test.h"

namespace flow4d {
namespace {

DeviceInfo fake(uint32_t index, const std::string& name, int rank, bool usable = true) {
  DeviceInfo d;
  d.index = index;
  d.name = name;
  d.type_rank = rank;
  d.type = std::to_string(rank);
  d.usable = usable;
  if (!usable) d.unusable_reason = "Vulkan 1.1.0 < 1.2";
  return d;
}

std::string error_of(const std::vector<DeviceInfo>& devices, const std::string& selector) {
  try {
    select_device(devices, selector);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(DeviceSelectTest, DefaultPrefersDiscreteThenIntegratedThenVirtualThenCpu) {
  const std::vector<DeviceInfo> devs = {fake(0, "llvmpipe", 1), fake(1, "Intel UHD", 3), fake(2, "Radeon RX", 4),
                                        fake(3, "virtio", 2)};
  EXPECT_EQ(select_device(devs, "").index, 2u);
  EXPECT_EQ(select_device({devs[0], devs[1], devs[3]}, "").name, "Intel UHD");
  EXPECT_EQ(select_device({devs[0], devs[3]}, "").name, "virtio");
  EXPECT_EQ(select_device({devs[0]}, "").name, "llvmpipe");
}

TEST(DeviceSelectTest, TiesGoToTheLowestIndexAndUnusableDevicesAreSkipped) {
  EXPECT_EQ(select_device({fake(0, "A", 4), fake(1, "B", 4)}, "").index, 0u);
  EXPECT_EQ(select_device({fake(0, "old GPU", 4, false), fake(1, "llvmpipe", 1)}, "").index, 1u);
  EXPECT_NE(error_of({fake(0, "old GPU", 4, false)}, "").find("no usable Vulkan device"), std::string::npos);
}

TEST(DeviceSelectTest, ByIndexAndByCaseInsensitiveName) {
  const std::vector<DeviceInfo> devs = {fake(0, "llvmpipe (LLVM 15)", 1), fake(1, "NVIDIA GeForce RTX 3090", 4)};
  EXPECT_EQ(select_device(devs, "0").index, 0u);
  EXPECT_EQ(select_device(devs, "1").index, 1u);
  EXPECT_EQ(select_device(devs, "rtx").index, 1u);
  EXPECT_EQ(select_device(devs, "LLVMPIPE").index, 0u);
}

TEST(DeviceSelectTest, ErrorsNameTheDevicesThatExist) {
  const std::vector<DeviceInfo> devs = {fake(0, "llvmpipe", 1), fake(1, "old GPU", 4, false)};
  const std::string none = error_of(devs, "radeon");
  EXPECT_NE(none.find("'radeon'"), std::string::npos) << none;
  EXPECT_NE(none.find("0: llvmpipe"), std::string::npos) << none;
  EXPECT_NE(error_of(devs, "7").find("out of range"), std::string::npos);
  EXPECT_NE(error_of(devs, "99999999999999999999").find("out of range"), std::string::npos);
  EXPECT_NE(error_of(devs, "old").find("cannot run flow4d-vk"), std::string::npos);
}

class RealDeviceTest : public test::GpuTest {};

TEST_F(RealDeviceTest, ListedDevicesHaveRealLimits) {
  const auto devices = list_devices();
  ASSERT_FALSE(devices.empty());
  for (const auto& d : devices) {
    if (!d.usable) continue;
    EXPECT_FALSE(d.name.empty());
    EXPECT_GT(d.subgroup_size, 0u) << d.name;
    EXPECT_GE(d.max_shared_memory, 16384u) << d.name;           // Vulkan's required minimum
    EXPECT_GE(d.max_storage_buffer_range, 1u << 27) << d.name;  // 128 MiB: the 1.2 minimum
    EXPECT_GE(d.max_workgroup_invocations, 128u) << d.name;
  }
  // The suite's Context is on one of them, with the same numbers.
  const auto& mine = ctx().info();
  ASSERT_LT(mine.index, devices.size());
  EXPECT_EQ(devices[mine.index].name, mine.name);
  EXPECT_EQ(ctx().limits().subgroup_size, mine.subgroup_size);
  EXPECT_EQ(ctx().limits().max_storage_buffer_range, mine.max_storage_buffer_range);
}

TEST_F(RealDeviceTest, ContextOpensTheDeviceNamed) {
  const std::string name = ctx().info().name;
  const std::string part = name.substr(0, std::min<size_t>(name.size(), 6));
  vk::Context by_name({.device = part, .validation = true});
  EXPECT_EQ(by_name.info().name.find(part), 0u);
  vk::Context by_index({.device = std::to_string(ctx().info().index), .validation = true});
  EXPECT_EQ(by_index.info().name, name);
  EXPECT_THROW(vk::Context({.device = "no-such-device-xyz"}), Error);
}

// Runs the flow4d command with no usable ICD: it must say so and exit non-zero, not crash.
TEST(NoDeviceTest, CommandExplainsMissingDriver) {
  const std::string cmd = std::string("env VK_DRIVER_FILES=/nonexistent/flow4d_test_icd.json VK_ICD_FILENAMES= ") +
                          FLOW4D_CLI_PATH + " devices 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  std::array<char, 512> buf;
  while (fgets(buf.data(), buf.size(), p)) out += buf.data();
  const int status = pclose(p);
  ASSERT_TRUE(WIFEXITED(status)) << "flow4d died from a signal: " << out;
  EXPECT_EQ(WEXITSTATUS(status), 1) << out;
  EXPECT_NE(out.find("no Vulkan driver found"), std::string::npos) << out;
  EXPECT_NE(out.find("mesa-vulkan-drivers"), std::string::npos) << out;
}

}  // namespace
}  // namespace flow4d
