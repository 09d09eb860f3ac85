#include "loader.hpp"

#include <dirent.h>
#include <dlfcn.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <mutex>

namespace egk::loader {
namespace {

bool tracing() {
  const char* debug = std::getenv("EGK_PLUGIN_DEBUG");
  return debug && *debug && std::strcmp(debug, "0") != 0;
}

void trace(const std::string& message) {
  if (tracing()) std::fprintf(stderr, "egk plugins: %s\n", message.c_str());
}

std::string lower(std::string text) {
  for (char& c : text) c = char(std::tolower(static_cast<unsigned char>(c)));
  return text;
}

std::vector<std::string> search_folders() {
  std::vector<std::string> folders;
  if (const char* env = std::getenv("EGK_PLUGIN_PATH")) {
    std::string list = env;
    std::size_t begin = 0;
    while (begin <= list.size()) {
      const std::size_t end = std::min(list.find(':', begin), list.size());
      if (end > begin) folders.push_back(list.substr(begin, end - begin));
      begin = end + 1;
    }
  }
  Dl_info info;
  if (dladdr(reinterpret_cast<void*>(&egk_version), &info) && info.dli_fname) {
    std::string library = info.dli_fname;
    const std::size_t slash = library.rfind('/');
    const std::string folder = slash == std::string::npos ? "." : library.substr(0, slash);
    folders.push_back(folder + "/egk/plugins");
  }
  return folders;
}

std::vector<std::string> plugin_files(const std::string& folder) {
  std::vector<std::string> files;
  DIR* dir = opendir(folder.c_str());
  if (!dir) {
    trace("no folder " + folder);
    return files;
  }
  while (const dirent* item = readdir(dir)) {
    const std::string name = item->d_name;
    if (name.rfind("egk_plugin_", 0) == 0 && name.size() > 3 && name.compare(name.size() - 3, 3, ".so") == 0)
      files.push_back(folder + "/" + name);
  }
  closedir(dir);
  std::sort(files.begin(), files.end());
  return files;
}

bool registered(const Registry& registry, egk_plugin_kind kind, const char* name) {
  for (const Entry& e : registry.entries)
    if (e.kind == kind && lower(e.name) == lower(name)) return true;
  return false;
}

// What a descriptor says that the loader must not act on: a count without its array, a count no plugin
// needs (a garbage value would walk through memory), a name that is missing, empty or not printable.
constexpr std::size_t kMaxPluginEntries = 64;
constexpr std::size_t kMaxNameLength = 64, kMaxTextLength = 1024;

bool printable_text(const char* text, std::size_t max_length, bool may_be_empty) {
  if (!text) return may_be_empty;
  const std::size_t length = strnlen(text, max_length + 1);
  if (length > max_length || (length == 0 && !may_be_empty)) return false;
  for (std::size_t i = 0; i < length; ++i)
    if (static_cast<unsigned char>(text[i]) < 0x20 || text[i] == 0x7F) return false;
  return true;
}

template <class Desc>
std::string list_problem(const char* what, std::size_t count, const Desc* list) {
  if (count > kMaxPluginEntries)
    return std::string(what) + "_count " + std::to_string(count) + " is above " +
           std::to_string(kMaxPluginEntries);
  if (count > 0 && !list)
    return std::string(what) + "_count is " + std::to_string(count) + " but " + what + "s is NULL";
  for (std::size_t i = 0; i < count; ++i) {
    const std::string at = std::string(what) + " " + std::to_string(i);
    if (!printable_text(list[i].name, kMaxNameLength, false)) return at + " has no printable name";
    if (!printable_text(list[i].extensions, kMaxTextLength, true) ||
        !printable_text(list[i].description, kMaxTextLength, true))
      return at + " has an extension list or description that is not printable text";
  }
  return "";
}

// The plugin ABI versions this library loads: 2 (egk 0.2: the descriptor ends at `exporters`) and 3.
constexpr std::uint32_t kOldestPluginAbi = 2;

// Whether the descriptor has the kernel-reader fields: ABI 3 with a struct_size that covers them (0, a
// descriptor written for ABI 2 and compiled against this header, has none).
bool has_kernel_readers(const egk_plugin_desc& desc) {
  return desc.abi_version >= 3 && desc.struct_size != 0;
}

std::string descriptor_problem(const egk_plugin_desc& desc) {
  std::string problem = list_problem("reader", desc.reader_count, desc.readers);
  if (problem.empty()) problem = list_problem("exporter", desc.exporter_count, desc.exporters);
  if (problem.empty() && desc.abi_version >= 3) {
    if (desc.struct_size != 0 && desc.struct_size != sizeof(egk_plugin_desc))
      problem = "struct_size is " + std::to_string(desc.struct_size) + ", this library knows 0 and " +
                std::to_string(sizeof(egk_plugin_desc));
    else if (desc.struct_size == 0 && (desc.kernel_reader_count != 0 || desc.kernel_readers))
      problem = "kernel readers are listed but struct_size is 0 (set it to sizeof(egk_plugin_desc))";
    else if (has_kernel_readers(desc))
      problem = list_problem("kernel_reader", desc.kernel_reader_count, desc.kernel_readers);
  }
  return problem.empty() ? "" : "descriptor refused: " + problem;
}

// An entry's functions, from its kind's descriptor.
void set_functions(Entry& entry, const egk_reader_desc& reader) {
  entry.read = reader.read;
}
void set_functions(Entry& entry, const egk_exporter_desc& exporter) {
  entry.write = exporter.write;
  entry.merge = exporter.merge;
}
void set_functions(Entry& entry, const egk_kernel_reader_desc& kernel_reader) {
  entry.read_kernels = kernel_reader.read;
}

const char* kind_name(egk_plugin_kind kind) {
  return kind == EGK_PLUGIN_READER ? "reader" : kind == EGK_PLUGIN_EXPORTER ? "exporter" : "kernel reader";
}

// Registers the named entries of a descriptor's list that have their function; the first of a name wins.
template <class Desc>
void register_list(Registry& registry, const std::string& file, egk_plugin_kind kind, std::size_t count,
                   const Desc* list) {
  const std::string what = kind_name(kind);
  for (std::size_t i = 0; i < count; ++i) {
    const Desc& d = list[i];
    Entry entry{kind, d.name, d.extensions ? d.extensions : "", d.description ? d.description : "", file};
    set_functions(entry, d);
    if (!d.name || !(entry.read || entry.write || entry.read_kernels)) continue;
    if (registered(registry, kind, d.name)) {
      trace(what + " " + d.name + " from " + file + " shadowed by an earlier one");
      continue;
    }
    registry.entries.push_back(entry);
    trace(what + " " + d.name + " from " + file);
  }
}

void load_one(Registry& registry, const std::string& file) {
  auto refuse = [&](const std::string& why) {
    registry.problems.push_back(file + ": " + why);
    trace("refused " + file + ": " + why);
  };
  void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);  // never dlclose'd
  if (!handle) return refuse(dlerror());
  auto entry = reinterpret_cast<egk_plugin_entry_fn>(dlsym(handle, EGK_PLUGIN_ENTRY_SYMBOL));
  if (!entry) return refuse("no symbol " EGK_PLUGIN_ENTRY_SYMBOL);
  const egk_plugin_desc* desc = entry();
  if (!desc) return refuse("entry returned NULL");
  if (desc->abi_version < kOldestPluginAbi || desc->abi_version > EGK_PLUGIN_ABI_VERSION)
    return refuse("plugin ABI version " + std::to_string(desc->abi_version) + ", this library needs " +
                  std::to_string(kOldestPluginAbi) + " or " + std::to_string(EGK_PLUGIN_ABI_VERSION));
  if (const std::string problem = descriptor_problem(*desc); !problem.empty()) return refuse(problem);
  register_list(registry, file, EGK_PLUGIN_READER, desc->reader_count, desc->readers);
  register_list(registry, file, EGK_PLUGIN_EXPORTER, desc->exporter_count, desc->exporters);
  if (has_kernel_readers(*desc))
    register_list(registry, file, EGK_PLUGIN_KERNEL_READER, desc->kernel_reader_count, desc->kernel_readers);
}

bool has_extension(const char* list, const std::string& extension) {
  const std::string text = lower(list);
  std::size_t begin = 0;
  while (begin <= text.size()) {
    const std::size_t end = std::min(text.find(';', begin), text.size());
    if (text.compare(begin, end - begin, extension) == 0 && end > begin) return true;
    begin = end + 1;
  }
  return false;
}

std::string extension_of(const char* path) {
  const std::string text = path ? path : "";
  const std::size_t dot = text.rfind('.');
  const std::size_t slash = text.rfind('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  return lower(text.substr(dot + 1));
}

}  // namespace

const Registry& registry() {
  static Registry instance;
  static std::once_flag once;
  std::call_once(once, [] {
    for (const std::string& folder : search_folders()) {
      trace("searching " + folder);
      for (const std::string& file : plugin_files(folder)) load_one(instance, file);
    }
  });
  return instance;
}

const Entry* find(egk_plugin_kind kind, const char* format, const char* path) {
  const std::string extension = extension_of(path);
  for (const Entry& e : registry().entries) {
    if (e.kind != kind) continue;
    if (format ? lower(e.name) == lower(format) : has_extension(e.extensions, extension)) return &e;
  }
  return nullptr;
}

std::string not_found_message(egk_plugin_kind kind, const char* format, const char* path) {
  const char* what = kind_name(kind);
  const std::string flag = kind == EGK_PLUGIN_READER     ? "--input-format NAME, "
                           : kind == EGK_PLUGIN_EXPORTER ? "--format NAME, "
                                                         : "";
  const std::string extension = extension_of(path);
  std::string message = format              ? std::string("no ") + what + " named '" + format + "'"
                        : extension.empty() ? std::string(path ? path : "") + " has no extension: name the " +
                                                  what + " (" + flag + "options.format)"
                                            : std::string("no ") + what + " for the extension '." +
                                                  extension + "' of " + (path ? path : "");
  std::string names;
  for (const Entry& e : registry().entries)
    if (e.kind == kind) names += (names.empty() ? "" : ", ") + std::string(e.name);
  message += names.empty() ? std::string(" (no ") + what + " plugins were found; see EGK_PLUGIN_DEBUG=1)"
                           : " (known: " + names + ")";
  // A refused plugin (wrong ABI version, missing entry point) may be the one the caller meant.
  for (const std::string& problem : registry().problems) message += "; refused " + problem;
  return message;
}

}  // namespace egk::loader
