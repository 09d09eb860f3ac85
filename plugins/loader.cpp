#include "loader.hpp"

#include <dirent.h>
#include <dlfcn.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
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

std::string descriptor_problem(const egk_plugin_desc& desc) {
  std::string problem = list_problem("reader", desc.reader_count, desc.readers);
  if (problem.empty()) problem = list_problem("exporter", desc.exporter_count, desc.exporters);
  return problem.empty() ? "" : "descriptor refused: " + problem;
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
  if (desc->abi_version != EGK_PLUGIN_ABI_VERSION)
    return refuse("plugin ABI version " + std::to_string(desc->abi_version) + ", this library needs " +
                  std::to_string(EGK_PLUGIN_ABI_VERSION));
  if (const std::string problem = descriptor_problem(*desc); !problem.empty()) return refuse(problem);
  for (std::size_t i = 0; i < desc->reader_count; ++i) {
    const egk_reader_desc& r = desc->readers[i];
    if (!r.name || !r.read) continue;
    if (registered(registry, EGK_PLUGIN_READER, r.name)) {
      trace("reader " + std::string(r.name) + " from " + file + " shadowed by an earlier one");
      continue;
    }
    registry.entries.push_back({EGK_PLUGIN_READER, r.name, r.extensions ? r.extensions : "",
                                r.description ? r.description : "", file, r.read, nullptr});
    trace("reader " + std::string(r.name) + " from " + file);
  }
  for (std::size_t i = 0; i < desc->exporter_count; ++i) {
    const egk_exporter_desc& x = desc->exporters[i];
    if (!x.name || !x.write) continue;
    if (registered(registry, EGK_PLUGIN_EXPORTER, x.name)) {
      trace("exporter " + std::string(x.name) + " from " + file + " shadowed by an earlier one");
      continue;
    }
    registry.entries.push_back({EGK_PLUGIN_EXPORTER, x.name, x.extensions ? x.extensions : "",
                                x.description ? x.description : "", file, nullptr, x.write, x.merge});
    trace("exporter " + std::string(x.name) + " from " + file);
  }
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
  const char* what = kind == EGK_PLUGIN_READER ? "reader" : "exporter";
  const std::string extension = extension_of(path);
  std::string message =
      format ? std::string("no ") + what + " named '" + format + "'"
      : extension.empty()
          ? std::string(path ? path : "") + " has no extension: name the " + what + " (--" +
                (kind == EGK_PLUGIN_READER ? "input-" : "") + "format NAME, options.format)"
          : std::string("no ") + what + " for the extension '." + extension + "' of " + (path ? path : "");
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
