// Shared by the reader plugins (header-only, public API only): reading a whole input file, and quoting
// file content in messages.
#pragma once
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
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

}  // namespace egk_read
