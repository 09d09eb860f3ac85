// Reading a whole file for reader plugins (header-only, public API only).
#pragma once
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "egk/egk_plugin.h"

namespace egk_plugins {

// Reads path into bytes; on failure records the error and returns its status.
inline egk_status read_file_bytes(const char* path, std::vector<unsigned char>& bytes) {
  std::FILE* file = std::fopen(path, "rb");
  if (!file) return egk_plugin_error(EGK_ERROR_IO, "cannot open %s: %s", path, std::strerror(errno));
  bytes.clear();
  unsigned char buffer[1 << 16];
  std::size_t got;
  while ((got = std::fread(buffer, 1, sizeof buffer, file)) > 0)
    bytes.insert(bytes.end(), buffer, buffer + got);
  const bool failed = std::ferror(file) != 0;
  std::fclose(file);
  if (failed) return egk_plugin_error(EGK_ERROR_IO, "cannot read %s", path);
  return EGK_OK;
}

}  // namespace egk_plugins
