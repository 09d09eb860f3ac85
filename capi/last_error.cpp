// Status strings, the per-thread last error and the error callback.
#include <cstdarg>
#include <cstdio>
#include <mutex>

#include "egk/egk_plugin.h"
#include "last_error.hpp"

namespace egk::capi {
namespace {

thread_local std::string last_error;
std::mutex callback_mutex;
egk_error_callback error_callback = nullptr;
void* error_callback_data = nullptr;

}  // namespace

// Bytes of a message that a terminal or log could misread (control characters, invalid UTF-8) are
// written as \xNN: messages may quote paths and file content.
std::string printable(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size();) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    std::size_t length = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xE ? 3 : (c >> 3) == 0x1E ? 4 : 0;
    bool valid = length > 0 && i + length <= text.size() && !(length == 1 && (c < 0x20 || c == 0x7F));
    for (std::size_t k = 1; valid && k < length; ++k)
      valid = (static_cast<unsigned char>(text[i + k]) & 0xC0) == 0x80;
    if (valid) {
      out.append(text, i, length);
      i += length;
    } else {
      char escaped[5];
      std::snprintf(escaped, sizeof escaped, "\\x%02X", c);
      out += escaped;
      ++i;
    }
  }
  return out;
}

egk_status fail(egk_status status, const std::string& message) {
  // The callback may call egk, which may fail and call it again: it is not re-entered on this thread.
  thread_local bool in_callback = false;
  std::string recorded;
  try {
    recorded = printable(message);
    last_error = recorded;
  } catch (...) {
    // keep the old message rather than throw
  }
  egk_error_callback callback;
  void* data;
  {
    std::lock_guard<std::mutex> lock(callback_mutex);
    callback = error_callback;
    data = error_callback_data;
  }
  if (callback && !in_callback) {
    in_callback = true;
    callback(data, status, recorded.c_str());
    in_callback = false;
    try {
      last_error = recorded;  // egk calls made by the callback do not replace this failure's message
    } catch (...) {
    }
  }
  return status;
}

void clear_error() {
  last_error.clear();
}

egk_status status_of(ErrorCode code) {
  switch (code) {
    case ErrorCode::InvalidArgument:
      return EGK_ERROR_INVALID_ARGUMENT;
    case ErrorCode::TooFewPoints:
      return EGK_ERROR_TOO_FEW_POINTS;
    case ErrorCode::Degenerate:
      return EGK_ERROR_DEGENERATE;
    case ErrorCode::NonFinite:
      return EGK_ERROR_NONFINITE;
    case ErrorCode::Cancelled:
      return EGK_ERROR_CANCELLED;
    case ErrorCode::OutOfRange:
      return EGK_ERROR_OUT_OF_RANGE;
    case ErrorCode::Io:
      return EGK_ERROR_IO;
    case ErrorCode::Format:
      return EGK_ERROR_FORMAT;
    case ErrorCode::Plugin:
      return EGK_ERROR_PLUGIN;
    case ErrorCode::NotFound:
      return EGK_ERROR_NOT_FOUND;
  }
  return EGK_ERROR_INTERNAL;
}

}  // namespace egk::capi

extern "C" {

const char* egk_status_string(egk_status status) {
  switch (status) {
    case EGK_OK:
      return "ok";
    case EGK_ERROR_INVALID_ARGUMENT:
      return "invalid argument";
    case EGK_ERROR_NULL_POINTER:
      return "NULL handle or pointer";
    case EGK_ERROR_STRUCT_SIZE:
      return "unknown struct_size";
    case EGK_ERROR_TOO_FEW_POINTS:
      return "too few points";
    case EGK_ERROR_DEGENERATE:
      return "degenerate input";
    case EGK_ERROR_NONFINITE:
      return "NaN or infinite number";
    case EGK_ERROR_CANCELLED:
      return "cancelled";
    case EGK_ERROR_OUT_OF_MEMORY:
      return "out of memory";
    case EGK_ERROR_IO:
      return "input/output error";
    case EGK_ERROR_FORMAT:
      return "malformed file";
    case EGK_ERROR_PLUGIN:
      return "plugin error";
    case EGK_ERROR_NOT_FOUND:
      return "not found";
    case EGK_ERROR_OUT_OF_RANGE:
      return "index or magnitude out of range";
    case EGK_ERROR_INTERNAL:
      return "internal error";
  }
  return "unknown status";
}

const char* egk_last_error_message(void) {
  return egk::capi::last_error.c_str();
}

egk_status egk_set_error_callback(egk_error_callback callback, void* user_data) {
  std::lock_guard<std::mutex> lock(egk::capi::callback_mutex);
  egk::capi::error_callback = callback;
  egk::capi::error_callback_data = user_data;
  return EGK_OK;
}

egk_status egk_plugin_error(egk_status status, const char* format, ...) {
  char buffer[1024];
  va_list args;
  va_start(args, format);
  std::vsnprintf(buffer, sizeof buffer, format ? format : "(no message)", args);
  va_end(args);
  return egk::capi::fail(status, buffer);
}

unsigned egk_version(void) {
  return EGK_VERSION_NUMBER;
}

const char* egk_version_string(void) {
#define EGK_STR2(x) #x
#define EGK_STR(x) EGK_STR2(x)
  return EGK_STR(EGK_VERSION_MAJOR) "." EGK_STR(EGK_VERSION_MINOR) "." EGK_STR(EGK_VERSION_PATCH);
}

}  // extern "C"
