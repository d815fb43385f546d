// The environment's device choice, for callers that list devices themselves (flow4d devices).
#include "flow4d/device.h"

#include "api/runtime_environment.h"

namespace flow4d {

std::string device_selector_from_environment() { return api::runtime_options_from_environment().device; }

}  // namespace flow4d
