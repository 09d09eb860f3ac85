// Writing a file atomically for exporter plugins (header-only, public API only): the data goes to a
// temporary file beside the target, which is renamed over the target only when everything succeeded.
#pragma once
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

#include "egk/egk_plugin.h"

namespace egk_exporters {

// Calls write(FILE*) -> egk_status on a temporary file beside path; renames it to path on success,
// removes it on any failure (the target is then untouched).
template <class Write>
egk_status write_atomically(const char* path, const char* mode, Write&& write) {
  std::string temporary = std::string(path) + ".tmp.XXXXXX";
  const int descriptor = mkstemp(temporary.data());
  if (descriptor < 0)
    return egk_plugin_error(EGK_ERROR_IO, "cannot create a file beside %s: %s", path, std::strerror(errno));
  const mode_t mask = umask(0);  // mkstemp makes 0600 files: give the usual 0666 & ~umask
  umask(mask);
  fchmod(descriptor, 0666 & ~mask);
  std::FILE* file = fdopen(descriptor, mode);
  if (!file) {
    close(descriptor);
    unlink(temporary.c_str());
    return egk_plugin_error(EGK_ERROR_IO, "cannot write %s: %s", temporary.c_str(), std::strerror(errno));
  }
  egk_status status = write(file);
  const bool write_failed = std::ferror(file) != 0;
  if ((std::fclose(file) != 0 || write_failed) && status == EGK_OK)
    status = egk_plugin_error(EGK_ERROR_IO, "writing %s failed: %s", path, std::strerror(errno));
  if (status == EGK_OK && std::rename(temporary.c_str(), path) != 0)
    status = egk_plugin_error(EGK_ERROR_IO, "cannot rename %s to %s: %s", temporary.c_str(), path,
                              std::strerror(errno));
  if (status != EGK_OK) unlink(temporary.c_str());
  return status;
}

}  // namespace egk_exporters

namespace egk_exporters {

// For writers that open files by name (OpenVDB): write(temporary_path) -> egk_status writes the whole file;
// it is renamed over path on success and removed on failure.
template <class Write>
egk_status write_atomically_by_name(const char* path, Write&& write) {
  std::string temporary = std::string(path) + ".tmp.XXXXXX";
  const int descriptor = mkstemp(temporary.data());
  if (descriptor < 0)
    return egk_plugin_error(EGK_ERROR_IO, "cannot create a file beside %s: %s", path, std::strerror(errno));
  const mode_t mask = umask(0);
  umask(mask);
  fchmod(descriptor, 0666 & ~mask);
  close(descriptor);
  egk_status status = write(temporary);
  if (status == EGK_OK && std::rename(temporary.c_str(), path) != 0)
    status = egk_plugin_error(EGK_ERROR_IO, "cannot rename %s to %s: %s", temporary.c_str(), path,
                              std::strerror(errno));
  if (status != EGK_OK) unlink(temporary.c_str());
  return status;
}

}  // namespace egk_exporters
