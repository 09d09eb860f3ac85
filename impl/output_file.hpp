// Output files: the rules every file egk writes follows (docs/errors.md, "Output files"), and the
// atomic write by a temporary file in the target's folder.
#pragma once
#include <sys/stat.h>

#include <functional>
#include <string>

namespace egk {

// Where a write to a path goes: symbolic links resolved, the folder that holds the temporary file.
struct OutputTarget {
  std::string path;
  std::string folder;
  bool exists = false;
  struct stat status {};
};

// The target of a write to `path`, or throws Error(Io) where egk must not write: a folder, device,
// FIFO or socket; a file without write permission (a file with no write bit at all, even for root); a
// symbolic link to a missing file; a folder that does not exist.
OutputTarget resolve_output(const std::string& path);

// True where a and b name the same existing file (device and inode; links followed).
bool same_file(const std::string& a, const std::string& b);

// write(temporary_path) writes the whole file under a new temporary name (".egk-XXXXXX.tmp", fixed
// length) in the target's folder; when it returns true, the file is flushed to disk and renamed over the
// target (a replaced file keeps its permission bits, and its owner where allowed). When it returns false,
// or anything fails (Error(Io) thrown), the temporary file is removed and the target is untouched.
bool write_atomically(const std::string& path, const std::function<bool(const std::string&)>& write);

}  // namespace egk
