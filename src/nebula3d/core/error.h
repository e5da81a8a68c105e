// Errors that reach the user: one line that names the problem (CONTRACT §6).
#pragma once
#include <stdexcept>
#include <string>

namespace neb {

// Thrown for bad input (files, flags, sizes). The program prints what() on one
// line and exits non-zero.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

[[noreturn]] inline void fail(const std::string& message) { throw InputError(message); }

inline void require(bool condition, const std::string& message) {
  if (!condition) fail(message);
}

}  // namespace neb
