#pragma once
// The message of the flow4d::Error `f` throws, or "no error": tests match words in it.
#include <functional>
#include <string>

#include "flow4d/error.h"

namespace flow4d::test {

inline std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace flow4d::test
