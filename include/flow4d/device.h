#pragma once
// What the engine can tell a user about the Vulkan devices on their machine, and how it picks one.
#include <cstdint>
#include <string>
#include <vector>
#include "flow4d/export.h"

namespace flow4d {

struct FLOW4D_API DeviceInfo {
  uint32_t index = 0;  // position in the loader's enumeration, as --device N takes it
  std::string name;
  std::string type;   // "discrete GPU", "integrated GPU", "virtual GPU", "CPU", "other"
  int type_rank = 0;  // 4 discrete > 3 integrated > 2 virtual > 1 CPU > 0 other
  uint32_t vendor_id = 0, device_id = 0;
  std::string api_version;     // "1.3.230"
  std::string driver_version;  // decoded per vendor convention
  std::string driver_name, driver_info;

  uint32_t subgroup_size = 0;
  bool subgroup_arithmetic = false, subgroup_ballot = false, subgroup_shuffle = false;
  uint64_t max_shared_memory = 0;  // bytes per workgroup
  uint64_t max_storage_buffer_range = 0;
  uint64_t min_storage_buffer_offset_alignment = 0;
  uint32_t max_workgroup_invocations = 0;
  uint32_t max_workgroup_count[3] = {0, 0, 0};
  uint64_t device_local_bytes = 0;          // largest device-local heap
  bool host_visible_device_memory = false;  // device-local memory the host can map (UMA, lavapipe, iGPU)

  bool timestamps = false;  // compute queue supports timestamp queries
  double timestamp_period_ns = 0;
  bool shader_int64 = false, shader_float16 = false, storage_buffer_16bit = false;
  bool buffer_int64_atomics = false;

  bool usable = false;  // meets the engine's minimum: Vulkan 1.2 and a compute queue
  std::string unusable_reason;
};

// Every physical device the Vulkan loader reports. Throws flow4d::Error when there is no loader or no
// driver at all, with the packages and variables that fix it.
FLOW4D_API std::vector<DeviceInfo> list_devices();

// Picks a device: `selector` empty -> the best usable one by type (discrete > integrated > virtual > CPU,
// lowest index on ties); all digits -> that index; otherwise a case-insensitive name substring (the best
// ranked match). Throws flow4d::Error naming the devices that exist when nothing fits.
FLOW4D_API const DeviceInfo& select_device(const std::vector<DeviceInfo>& devices, const std::string& selector);

// The selector a caller that was given none should use: FLOW4D_DEVICE, or empty (the best device).
FLOW4D_API std::string device_selector_from_environment();

}  // namespace flow4d
