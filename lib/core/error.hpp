#pragma once
// One error type for everything a user can cause (bad input, bad files, violated
// invariants). Its message is a single line that a stage prints before exiting non-zero.
#include <stdexcept>
#include <string>

namespace percola {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace percola
