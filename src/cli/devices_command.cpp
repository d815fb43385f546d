// `flow4d devices`: what each Vulkan device offers the engine, and which one a run would pick.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "commands.h"
#include "flow4d/device.h"
#include "flow4d/error.h"

namespace flow4d::cli {

namespace {

std::string bytes_text(uint64_t b) {
  char buf[64];
  if (b >= (1ull << 30))
    std::snprintf(buf, sizeof buf, "%.1f GiB", b / double(1ull << 30));
  else if (b >= (1ull << 20))
    std::snprintf(buf, sizeof buf, "%.0f MiB", b / double(1ull << 20));
  else
    std::snprintf(buf, sizeof buf, "%.0f KiB", b / 1024.0);
  return buf;
}

const char* yes(bool b) { return b ? "yes" : "no"; }

void print_device(const DeviceInfo& d, bool chosen) {
  std::printf("%u: %s  [%s]%s\n", d.index, d.name.c_str(), d.type.c_str(), chosen ? "  <- selected" : "");
  std::printf("   Vulkan %s, driver %s %s%s%s\n", d.api_version.c_str(), d.driver_name.c_str(),
              d.driver_version.c_str(), d.driver_info.empty() ? "" : ", ", d.driver_info.c_str());
  std::printf("   vendor 0x%04x device 0x%04x\n", d.vendor_id, d.device_id);
  std::printf("   subgroup size %u (arithmetic %s, ballot %s, shuffle %s)\n", d.subgroup_size,
              yes(d.subgroup_arithmetic), yes(d.subgroup_ballot), yes(d.subgroup_shuffle));
  std::printf("   shared memory %s per workgroup, %u invocations per workgroup, workgroups %u x %u x %u\n",
              bytes_text(d.max_shared_memory).c_str(), d.max_workgroup_invocations, d.max_workgroup_count[0],
              d.max_workgroup_count[1], d.max_workgroup_count[2]);
  std::printf("   max storage buffer range %s, offset alignment %llu B\n",
              bytes_text(d.max_storage_buffer_range).c_str(),
              static_cast<unsigned long long>(d.min_storage_buffer_offset_alignment));
  std::printf("   device-local memory %s, host-mappable device memory %s\n", bytes_text(d.device_local_bytes).c_str(),
              yes(d.host_visible_device_memory));
  if (d.timestamps)
    std::printf("   timestamps yes (%.3g ns per tick)\n", d.timestamp_period_ns);
  else
    std::printf("   timestamps no (profiles will show no GPU times)\n");
  std::printf("   int64 %s, float16 %s, 16-bit storage %s, int64 buffer atomics %s\n", yes(d.shader_int64),
              yes(d.shader_float16), yes(d.storage_buffer_16bit), yes(d.buffer_int64_atomics));
  if (d.usable)
    std::printf("   usable by flow4d-vk: yes\n");
  else
    std::printf("   usable by flow4d-vk: no (%s)\n", d.unusable_reason.c_str());
}

}  // namespace

Action add_devices_command(CLI::App& app, const GlobalOptions& global) {
  auto* sub = app.add_subcommand("devices", "List Vulkan devices, their limits and the features the engine uses");
  (void)sub;
  return [&global] {
    const auto devices = list_devices();
    const std::string selector = global.device.empty() ? device_selector_from_environment() : global.device;
    const DeviceInfo* chosen = nullptr;
    std::string why_none;
    try {
      chosen = &select_device(devices, selector);
    } catch (const Error& e) {
      why_none = e.what();
    }
    for (const auto& d : devices) print_device(d, chosen == &d);
    if (!chosen) {
      std::fprintf(stderr, "flow4d: error: %s\n", why_none.c_str());
      return 1;
    }
    return 0;
  };
}

}  // namespace flow4d::cli
