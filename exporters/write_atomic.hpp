// Writing a file atomically for exporter plugins (header-only, public API only): C++ wrappers over
// egk_write_file, which holds the rules (a temporary file in the target's folder, renamed over the target
// only when everything succeeded; links followed; folders, devices and read-only files refused).
#pragma once
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>
#include <type_traits>

#include "egk/egk_plugin.h"

namespace egk_write {

// For writers that open files by name (OpenVDB, tinygltf): write(temporary_path) -> egk_status writes the
// whole file; it is renamed over path on success and removed on failure.
template <class Write>
egk_status write_atomically_by_name(const char* path, Write&& write) {
  auto call = [](void* user, const char* temporary) -> egk_status {
    return (*static_cast<std::remove_reference_t<Write>*>(user))(std::string(temporary));
  };
  return egk_write_file(path, call, &write);
}

// Calls write(FILE*) -> egk_status on a temporary file beside path (opened with mode); renames it to path
// on success, removes it on any failure (the target is then untouched). A write error (a full disk, the
// file size limit) fails the whole write even where write() did not notice it.
template <class Write>
egk_status write_atomically(const char* path, const char* mode, Write&& write) {
  return write_atomically_by_name(path, [&](const std::string& temporary) -> egk_status {
    std::FILE* file = std::fopen(temporary.c_str(), mode);
    if (!file)
      return egk_plugin_error(EGK_ERROR_IO, "cannot write %s: %s", temporary.c_str(), std::strerror(errno));
    egk_status status = write(file);
    const bool write_failed = std::fflush(file) != 0 || std::ferror(file) != 0;
    const int write_error = errno;
    const bool close_failed = std::fclose(file) != 0;
    if ((write_failed || close_failed) && status == EGK_OK)
      status = egk_plugin_error(EGK_ERROR_IO, "writing %s failed: %s", path,
                                std::strerror(write_failed ? write_error : errno));
    return status;
  });
}

}  // namespace egk_write
