// Errors of the egk core. The C ABI layer maps each code onto its pinned egk_status.
#pragma once
#include <stdexcept>
#include <string>

namespace egk {

enum class ErrorCode {
  InvalidArgument,
  TooFewPoints,
  Degenerate,
  NonFinite,
  Cancelled,
  OutOfRange,
  Io,
  Format,
  Plugin,
  NotFound,
};

struct Error : std::runtime_error {
  ErrorCode code;
  Error(ErrorCode error_code, const std::string& message) : std::runtime_error(message), code(error_code) {}
};

}  // namespace egk
