// Shared by the reader plugins (header-only, public API only): reading a whole input file, and quoting
// file content in messages.
#pragma once
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <new>
#include <string>
#include <vector>

#include "egk/egk_plugin.h"

namespace egk_read {

// At most this many bytes of file content are quoted in a message.
constexpr std::size_t kQuoteLimit = 32;

// File content for a message: the first kQuoteLimit bytes, every byte outside printable ASCII written as
// \xNN, and "..." when cut. Binary data never reaches a message raw.
inline std::string printable(const char* data, std::size_t size) {
  std::string out;
  const std::size_t shown = size < kQuoteLimit ? size : kQuoteLimit;
  for (std::size_t k = 0; k < shown; ++k) {
    const unsigned char c = static_cast<unsigned char>(data[k]);
    if (c >= 0x20 && c < 0x7f) {
      out += char(c);
    } else {
      char escaped[8];
      std::snprintf(escaped, sizeof escaped, "\\x%02X", unsigned(c));
      out += escaped;
    }
  }
  if (size > shown) out += "...";
  return out;
}

inline std::string printable(const std::string& text) {
  return printable(text.data(), text.size());
}

namespace detail {

struct FileDescriptor {
  int fd;
  ~FileDescriptor() {
    if (fd >= 0) ::close(fd);
  }
};

inline egk_status refuse_kind(const char* path, mode_t mode) {
  if (S_ISDIR(mode)) return egk_plugin_error(EGK_ERROR_IO, "%s is a folder, not a file", path);
  return egk_plugin_error(EGK_ERROR_IO, "%s is not a regular file (a device, FIFO or socket)", path);
}

}  // namespace detail

// Reads the regular file at path into bytes; on failure records the error and returns its status.
// Nothing can block or run forever: the file is opened without blocking (a FIFO without a writer would
// block a plain open), anything but a regular file (a folder, a device such as /dev/zero, a FIFO, a
// socket) is refused before a byte is read, and exactly the size fstat gave is read (a file that grows
// meanwhile is read up to that size; one that shrinks is refused). So bytes never exceeds the file's
// size, the basis of every reader's memory bound.
inline egk_status read_file_bytes(const char* path, std::vector<unsigned char>& bytes) {
  bytes.clear();
  detail::FileDescriptor file{::open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC)};
  struct stat info;
  if (file.fd < 0) {
    const int error = errno;
    if (::stat(path, &info) == 0 && !S_ISREG(info.st_mode)) return detail::refuse_kind(path, info.st_mode);
    return egk_plugin_error(EGK_ERROR_IO, "cannot open %s: %s", path, std::strerror(error));
  }
  if (::fstat(file.fd, &info) != 0)
    return egk_plugin_error(EGK_ERROR_IO, "cannot stat %s: %s", path, std::strerror(errno));
  if (!S_ISREG(info.st_mode)) return detail::refuse_kind(path, info.st_mode);
  const int flags = ::fcntl(file.fd, F_GETFL);  // a regular file: plain blocking reads from here on
  if (flags >= 0) ::fcntl(file.fd, F_SETFL, flags & ~O_NONBLOCK);

  const unsigned long long size = static_cast<unsigned long long>(info.st_size);
  try {
    if (size > bytes.max_size()) throw std::bad_alloc();
    bytes.resize(std::size_t(size));
  } catch (const std::bad_alloc&) {
    return egk_plugin_error(EGK_ERROR_OUT_OF_MEMORY, "%s: cannot hold its %llu bytes in memory", path, size);
  }
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t got = ::read(file.fd, bytes.data() + done, bytes.size() - done);
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) return egk_plugin_error(EGK_ERROR_IO, "cannot read %s: %s", path, std::strerror(errno));
    if (got == 0)
      return egk_plugin_error(EGK_ERROR_IO, "%s shrank while being read (%zu of %llu bytes)", path, done,
                              size);
    done += std::size_t(got);
  }
  return EGK_OK;
}

// Hands what a reader read to the (fresh) context, copied: count points at x[i * stride], y[...], z[...]
// (stride in bytes), their values (none if empty), the structured grid of dims where every one is at
// least 2, the tetrahedra (4 point indices each; none if empty).
inline egk_status fill_context(egk_context context, const double* x, const double* y, const double* z,
                               std::size_t count, std::size_t stride, const std::vector<double>& values,
                               const std::size_t dims[3], const std::vector<int64_t>& tets) {
  egk_status status = egk_context_set_points(context, x, y, z, count, stride, EGK_ARRAY_COPY);
  if (status == EGK_OK && !values.empty())
    status = egk_context_set_values(context, values.data(), count, sizeof(double), EGK_ARRAY_COPY);
  if (status == EGK_OK && dims[0] >= 2 && dims[1] >= 2 && dims[2] >= 2)
    status = egk_context_set_structured(context, dims[0], dims[1], dims[2]);
  if (status == EGK_OK && !tets.empty())
    status = egk_context_set_tetrahedra(context, tets.data(), tets.size() / 4, EGK_ARRAY_COPY);
  return status;
}

// refuse_steps: for a reader whose files hold one time step (a field on cells it checks itself).
// refuse_steps_and_cell_data: for a reader whose files hold one time step and a field at the points only:
// options->step other than 0 (or -1, the last = the only one) and cell_data = centers are refused, naming the
// format, so that --step and --cell-data never pass silently. (egk_read_file has checked both fields' ranges.)
inline egk_status refuse_steps(const char* path, const egk_read_options* options, const char* format) {
  if (!options || options->step == 0 || options->step == -1) return EGK_OK;
  return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT,
                          "%s: a %s file holds one time step: step %d does not exist (use 0)", path, format,
                          options->step);
}

inline egk_status refuse_steps_and_cell_data(const char* path, const egk_read_options* options,
                                             const char* format) {
  if (!options) return EGK_OK;
  if (const egk_status refused = refuse_steps(path, options, format)) return refused;
  if (options->cell_data == EGK_CELL_DATA_CENTERS)
    return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT,
                            "%s: a %s file gives its field at the points, not on cells: cell_data "
                            "centers does not apply",
                            path, format);
  return EGK_OK;
}

// Runs a reader's read(context, path, options), turning what it throws into a status with a message: no
// exception leaves a plugin.
template <class Read>
egk_status guarded_read(Read&& read, egk_context context, const char* path, const egk_read_options* options) {
  try {
    return read(context, path, options);
  } catch (const std::bad_alloc&) {
    return egk_plugin_error(EGK_ERROR_OUT_OF_MEMORY, "%s: out of memory while reading", path);
  } catch (const std::exception& error) {
    return egk_plugin_error(EGK_ERROR_FORMAT, "%s: %s", path, error.what());
  }
}

// The descriptor of a plugin of readers only.
template <std::size_t N>
constexpr egk_plugin_desc reader_plugin(const char* name, const egk_reader_desc (&readers)[N]) {
  return {EGK_PLUGIN_ABI_VERSION, name, N, readers, 0, nullptr, sizeof(egk_plugin_desc), 0, nullptr};
}

// The descriptor of a plugin of kernel readers only.
template <std::size_t N>
constexpr egk_plugin_desc kernel_reader_plugin(const char* name, const egk_kernel_reader_desc (&readers)[N]) {
  return {EGK_PLUGIN_ABI_VERSION, name, 0, nullptr, 0, nullptr, sizeof(egk_plugin_desc), N, readers};
}

}  // namespace egk_read

// Defines the plugin's entry symbol, returning the descriptor that egk_read::make_descriptor(name, list)
// makes (reader_plugin or kernel_reader_plugin).
#define EGK_READER_PLUGIN(make_descriptor, name, list)                               \
  extern "C" EGK_PLUGIN_EXPORT const egk_plugin_desc* egk_plugin_entry(void) {       \
    static constexpr egk_plugin_desc plugin = egk_read::make_descriptor(name, list); \
    return &plugin;                                                                  \
  }
