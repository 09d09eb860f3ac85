// Exporter plugin "vdb": the descriptor only. The exporter itself, with OpenVDB and its libraries, lives
// in egk_vdb_openvdb.so beside this file (write_vdb.cpp), loaded on the first write or merge: listing the
// plugins, reading and the other exporters never load OpenVDB (it is most of a process's start-up cost).
#include <dlfcn.h>

#include <cstddef>
#include <cstdlib>
#include <mutex>
#include <string>

#include "write_common.hpp"

namespace {

using WriteFn = egk_status (*)(egk_ensemble, const char*, const egk_export_options*);
using MergeFn = egk_status (*)(const char* const*, std::size_t, const char*, const egk_export_options*);

struct Exporter {
  WriteFn write = nullptr;
  MergeFn merge = nullptr;
  std::string problem;  // why it could not be loaded
};

// The folder of this plugin's own file, made absolute when the plugin is loaded (a relative plugin path
// would break if the host changed its working directory before its first vdb write).
std::string own_folder() {
  Dl_info info;
  if (!dladdr(reinterpret_cast<void*>(&own_folder), &info) || !info.dli_fname) return ".";
  const std::string file = info.dli_fname;
  const std::size_t slash = file.rfind('/');
  const std::string folder = slash == std::string::npos ? "." : file.substr(0, slash);
  char* absolute = realpath(folder.c_str(), nullptr);
  if (!absolute) return folder;
  const std::string resolved = absolute;
  std::free(absolute);
  return resolved;
}
const std::string kFolder = own_folder();

// Loads egk_vdb_openvdb.so once (thread-safe); never unloaded, like the plugins.
const Exporter& exporter() {
  static Exporter loaded;
  static std::once_flag once;
  std::call_once(once, [] {
    const std::string file = kFolder + "/egk_vdb_openvdb.so";
    void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
      const char* why = dlerror();
      loaded.problem = "cannot load " + file + ": " + (why ? why : "unknown error");
      return;
    }
    loaded.write = reinterpret_cast<WriteFn>(dlsym(handle, "egk_vdb_write"));
    loaded.merge = reinterpret_cast<MergeFn>(dlsym(handle, "egk_vdb_merge"));
    if (!loaded.write || !loaded.merge) loaded.problem = file + " lacks egk_vdb_write or egk_vdb_merge";
  });
  return loaded;
}

egk_status write_vdb(egk_ensemble ensemble, const char* path, const egk_export_options* options) {
  const Exporter& e = exporter();
  if (!e.problem.empty()) return egk_plugin_error(EGK_ERROR_PLUGIN, "vdb: %s", e.problem.c_str());
  return e.write(ensemble, path, options);
}

egk_status merge_vdb(const char* const* inputs, std::size_t input_count, const char* path,
                     const egk_export_options* options) {
  const Exporter& e = exporter();
  if (!e.problem.empty()) return egk_plugin_error(EGK_ERROR_PLUGIN, "vdb: %s", e.problem.c_str());
  return e.merge(inputs, input_count, path, options);
}

const egk_exporter_desc kExporters[] = {{"vdb", "vdb",
                                         "OpenVDB fog volumes density, weight, value (Blender, Houdini); "
                                         "mergeable",
                                         write_vdb, merge_vdb}};

}  // namespace

EGK_EXPORTER_PLUGIN("vdb", kExporters)
