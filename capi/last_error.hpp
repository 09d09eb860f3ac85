// Error recording and exception fencing of the C ABI.
#pragma once
#include <new>
#include <stdexcept>
#include <string>

#include "../impl/errors.hpp"
#include "egk/egk.h"

namespace egk::capi {

// Records status + message as the calling thread's last error, calls the error callback, returns status.
egk_status fail(egk_status status, const std::string& message);
void clear_error();
egk_status status_of(ErrorCode code);

// Runs body (returning egk_status) and turns every exception into a status: nothing C++ escapes.
template <class Body>
egk_status fenced(Body&& body) noexcept {
  try {
    clear_error();
    return body();
  } catch (const Error& error) {
    return fail(status_of(error.code), error.what());
  } catch (const std::bad_alloc&) {
    return fail(EGK_ERROR_OUT_OF_MEMORY, "out of memory");
  } catch (const std::exception& error) {
    return fail(EGK_ERROR_INTERNAL, std::string("internal error: ") + error.what());
  } catch (...) {
    return fail(EGK_ERROR_INTERNAL, "internal error: unknown exception");
  }
}

}  // namespace egk::capi
