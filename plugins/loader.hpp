// The plugin loader (part of libegk): finds, checks and registers reader and exporter plugins.
#pragma once
#include <string>
#include <vector>

#include "egk/egk_plugin.h"

namespace egk::loader {

struct Entry {
  egk_plugin_kind kind;
  const char* name;
  const char* extensions;
  const char* description;
  std::string path;  // the shared object
  egk_reader_fn read = nullptr;
  egk_exporter_fn write = nullptr;
  egk_merge_fn merge = nullptr;
  egk_kernel_reader_fn read_kernels = nullptr;
};

struct Registry {
  std::vector<Entry> entries;
  std::vector<std::string> problems;  // plugins that were refused, and why
};

// Loads the plugins once (thread-safe): EGK_PLUGIN_PATH folders first, then <libegk folder>/egk/plugins.
const Registry& registry();

// By name if format is given, else by the extension of path. nullptr if none.
const Entry* find(egk_plugin_kind kind, const char* format, const char* path);
std::string not_found_message(egk_plugin_kind kind, const char* format, const char* path);

}  // namespace egk::loader
