#include "output_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <climits>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "errors.hpp"

namespace egk {
namespace {

[[noreturn]] void io_error(const std::string& message) {
  throw Error(ErrorCode::Io, message);
}

std::string error_text() {
  return std::strerror(errno);
}

std::string folder_of(const std::string& path) {
  const std::size_t slash = path.rfind('/');
  return slash == std::string::npos ? "." : slash == 0 ? "/" : path.substr(0, slash);
}

// A new, empty file in target.folder, opened for writing; mode 0666 less the umask (the kernel applies
// it), or the replaced file's mode and owner.
int create_temporary(const OutputTarget& target, const std::string& path, std::string& temporary) {
  static const char letters[] = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789";
  std::uint64_t state = std::uint64_t(std::chrono::steady_clock::now().time_since_epoch().count()) ^
                        (std::uint64_t(getpid()) << 32) ^
                        std::uint64_t(reinterpret_cast<std::uintptr_t>(&temporary));
  for (int attempt = 0; attempt < 100; ++attempt) {
    std::string name = target.folder + "/.egk-";
    for (int k = 0; k < 6; ++k) {
      state = state * 6364136223846793005ull + 1442695040888963407ull;
      name += letters[(state >> 33) % (sizeof letters - 1)];
    }
    name += ".tmp";
    const int descriptor = open(name.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (descriptor >= 0) {
      if (target.exists) {
        if (fchown(descriptor, target.status.st_uid, target.status.st_gid) != 0) {
          // only root may give a file away: an ordinary user's rewrite is theirs, as with any editor
        }
        fchmod(descriptor, target.status.st_mode & 07777);
      }
      temporary = name;
      return descriptor;
    }
    if (errno != EEXIST) break;
  }
  io_error("cannot create a file beside " + path + ": " + error_text());
}

void sync_and_rename(const std::string& temporary, const OutputTarget& target, const std::string& path) {
  const int descriptor = open(temporary.c_str(), O_RDONLY | O_CLOEXEC);
  if (descriptor < 0) io_error("writing " + path + " failed: " + error_text());
  const bool synced = fsync(descriptor) == 0;
  const std::string sync_error = error_text();
  close(descriptor);
  if (!synced) io_error("writing " + path + " failed: " + sync_error);
  if (std::rename(temporary.c_str(), target.path.c_str()) != 0)
    io_error("cannot rename " + temporary + " to " + path + ": " + error_text());
}

}  // namespace

OutputTarget resolve_output(const std::string& path) {
  OutputTarget target;
  target.path = path;
  if (path.empty()) io_error("the output path is empty");
  struct stat link_status;
  if (lstat(path.c_str(), &link_status) != 0) {
    if (errno != ENOENT) io_error("cannot write " + path + ": " + error_text());
  } else {
    if (S_ISLNK(link_status.st_mode)) {
      char resolved[PATH_MAX];
      if (!realpath(path.c_str(), resolved))
        io_error(path + " is a symbolic link to a missing file (" + error_text() +
                 "): egk replaces the file a link points to, never the link");
      target.path = resolved;
    }
    if (stat(target.path.c_str(), &target.status) != 0)
      io_error("cannot write " + path + ": " + error_text());
    target.exists = true;
    if (S_ISDIR(target.status.st_mode)) io_error(path + " is a folder: egk writes only regular files");
    if (!S_ISREG(target.status.st_mode))
      io_error(path + " is not a regular file (a device, FIFO or socket): egk writes only regular files");
    // Root may write any file (access() says yes), so a file with no write bit at all counts as read-only.
    if ((target.status.st_mode & 0222) == 0 || access(target.path.c_str(), W_OK) != 0)
      io_error(path + " is read-only: egk does not replace a file it may not write");
  }
  target.folder = folder_of(target.path);
  struct stat folder_status;
  if (stat(target.folder.c_str(), &folder_status) != 0 || !S_ISDIR(folder_status.st_mode))
    io_error("cannot create a file beside " + path + ": its folder " + target.folder + " does not exist");
  return target;
}

bool same_file(const std::string& a, const std::string& b) {
  struct stat sa, sb;
  return stat(a.c_str(), &sa) == 0 && stat(b.c_str(), &sb) == 0 && sa.st_dev == sb.st_dev &&
         sa.st_ino == sb.st_ino;
}

bool write_atomically(const std::string& path, const std::function<bool(const std::string&)>& write) {
  const OutputTarget target = resolve_output(path);
  std::string temporary;
  close(create_temporary(target, path, temporary));
  try {
    if (!write(temporary)) {
      unlink(temporary.c_str());
      return false;
    }
    sync_and_rename(temporary, target, path);
  } catch (...) {
    unlink(temporary.c_str());
    throw;
  }
  return true;
}

}  // namespace egk
