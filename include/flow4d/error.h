#pragma once
// The one exception type the engine throws. Its message is written for the user: it says what was wrong
// with their input or machine and, where there is one, what to do about it.
#include <stdexcept>
#include <string>
#include "flow4d/export.h"

namespace flow4d {

class FLOW4D_API Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

}  // namespace flow4d
