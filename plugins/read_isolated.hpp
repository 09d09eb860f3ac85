// Shared by the reader plugins whose format is read by a third-party library (CGNS on HDF5/ADF, Exodus II
// on netCDF) that may crash or abort on a hostile file (header-only, public API only). The library calls
// run in a child process (fork): the child reads the file into a Mesh and streams it back through a pipe
// with its lengths; the parent bounds every length by the file's size before allocating, checks the mesh
// (point indices, value and dimension counts) and only then fills the context. A child that dies (a
// signal, an abort, exit()) becomes a FORMAT error naming the library and the signal. Before the library
// sees the file the parent checks that it is a regular file whose first bytes carry the format's signature.
// EGK_READER_IN_PROCESS=1 runs the read in the calling process (for fuzzing and debugging only).
#pragma once
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <algorithm>
#include <chrono>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "read_cells.hpp"
#include "read_common.hpp"

namespace egk_isolated {

// What a reader child hands back: points (xyz interleaved), one value per point or none, tetrahedra (4
// point indices each) and, for one structured block, its dimensions (else 0 0 0).
struct Mesh {
  std::vector<double> points;
  std::vector<double> values;
  std::vector<int64_t> tets;
  std::uint64_t dims[3] = {0, 0, 0};
};

// A refusal raised inside a reader (in the child or in process): status and message, without the path.
struct Failure {
  egk_status status;
  std::string message;
};

[[noreturn]] inline void fail(egk_status status, const std::string& message) {
  throw Failure{status, message};
}
[[noreturn]] inline void fail(const std::string& message) {
  throw Failure{EGK_ERROR_FORMAT, message};
}

// a * b, refused when the product overflows or exceeds limit (what the file can hold).
inline std::size_t bounded_product(std::uint64_t a, std::uint64_t b, std::uint64_t limit, const char* what) {
  const unsigned __int128 product = (unsigned __int128)a * b;
  if (product > limit)
    fail(std::string(what) + ": " + std::to_string(a) + " x " + std::to_string(b) +
         " is more than the file's " + std::to_string(limit) + " bytes can hold");
  return std::size_t(product);
}

// The file at path: a regular file of at least 8 bytes; its size and its first bytes (up to head.size()).
inline egk_status inspect_file(const char* path, std::uint64_t& size, std::vector<unsigned char>& head) {
  egk_read::detail::FileDescriptor file{::open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC)};
  struct stat info;
  if (file.fd < 0) {
    const int error = errno;
    if (::stat(path, &info) == 0 && !S_ISREG(info.st_mode))
      return egk_read::detail::refuse_kind(path, info.st_mode);
    return egk_plugin_error(EGK_ERROR_IO, "cannot open %s: %s", path, std::strerror(error));
  }
  if (::fstat(file.fd, &info) != 0)
    return egk_plugin_error(EGK_ERROR_IO, "cannot stat %s: %s", path, std::strerror(errno));
  if (!S_ISREG(info.st_mode)) return egk_read::detail::refuse_kind(path, info.st_mode);
  size = std::uint64_t(info.st_size);
  std::size_t done = 0;
  while (done < head.size()) {
    const ssize_t got = ::read(file.fd, head.data() + done, head.size() - done);
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) return egk_plugin_error(EGK_ERROR_IO, "cannot read %s: %s", path, std::strerror(errno));
    if (got == 0) break;
    done += std::size_t(got);
  }
  head.resize(done);
  return EGK_OK;
}

// HDF5's 8-byte signature, at byte 0 (a user block moves it to 512, 1024, ...: only 0 is looked at here).
inline bool has_hdf5_signature(const std::vector<unsigned char>& head) {
  static const unsigned char kSignature[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
  return head.size() >= 8 && std::memcmp(head.data(), kSignature, 8) == 0;
}

// A library's own error message for ours: non-printable bytes as \xNN, cut to 240 characters.
inline std::string library_message(const char* text) {
  if (!text) return "no message";
  std::string out;
  for (const char* c = text; *c && out.size() < 240; ++c) {
    if (*c == '\n') {
      out += ' ';
    } else {
      out += egk_read::printable(c, 1);
    }
  }
  return out;
}

namespace detail {

constexpr std::uint32_t kMagic = 0x45474b4d;  // "EGKM"
constexpr std::uint64_t kMessageLimit = 4096;

struct Header {
  std::uint32_t magic;
  std::int32_t status;
  std::uint64_t message_size, point_doubles, value_count, tet_indices, dims[3];
};

inline bool write_all(int fd, const void* data, std::size_t size) {
  const char* bytes = static_cast<const char*>(data);
  while (size > 0) {
    const ssize_t put = ::write(fd, bytes, size);
    if (put < 0 && errno == EINTR) continue;
    if (put <= 0) return false;
    bytes += put, size -= std::size_t(put);
  }
  return true;
}

using Clock = std::chrono::steady_clock;

// Reads size bytes, waiting for them until deadline at the latest (timed_out is then set): a child that
// blocks without using CPU time (a lock another thread of the caller held at the fork) cannot stall
// the caller for ever.
inline bool read_all(int fd, void* data, std::size_t size, Clock::time_point deadline, bool& timed_out) {
  char* bytes = static_cast<char*>(data);
  while (size > 0) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    if (left <= 0) return timed_out = true, false;
    pollfd ready = {fd, POLLIN, 0};
    const int polled = ::poll(&ready, 1, int(std::min<long long>(left, 60000)));
    if (polled < 0 && errno == EINTR) continue;
    if (polled < 0) return false;
    if (polled == 0) continue;  // the deadline is checked above
    const ssize_t got = ::read(fd, bytes, size);
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) return false;
    bytes += got, size -= std::size_t(got);
  }
  return true;
}

// The child's limits: CPU seconds, and the parent's wall-clock wait (four times as long, so that a busy
// machine does not cut a legitimate read short).
inline rlim_t cpu_seconds(std::uint64_t file_size) {
  return rlim_t(30 + (file_size >> 20));
}
inline std::chrono::seconds wall_limit(std::uint64_t file_size) {
  return std::chrono::seconds(4 * cpu_seconds(file_size));
}

// The process' address space now, in bytes (/proc/self/statm's first field; 0 if unknown).
inline std::uint64_t address_space_in_use() {
  FILE* statm = std::fopen("/proc/self/statm", "r");
  if (!statm) return 0;
  unsigned long long pages = 0;
  const bool got = std::fscanf(statm, "%llu", &pages) == 1;
  std::fclose(statm);
  return got ? std::uint64_t(pages) * std::uint64_t(::sysconf(_SC_PAGESIZE)) : 0;
}

// Runs read into mesh; a Failure or an exception becomes status + message.
inline egk_status run_read(const std::function<void(Mesh&)>& read, Mesh& mesh, std::string& message) {
  try {
    read(mesh);
    return EGK_OK;
  } catch (const Failure& failure) {
    message = failure.message;
    return failure.status;
  } catch (const std::bad_alloc&) {
    message = "out of memory while reading";
    return EGK_ERROR_OUT_OF_MEMORY;
  } catch (const std::exception& error) {
    message = error.what();
    return EGK_ERROR_FORMAT;
  }
}

// Whether this build runs under AddressSanitizer (its shadow memory needs far more address space).
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kAddressSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kAddressSanitizer = true;
#else
constexpr bool kAddressSanitizer = false;
#endif
#else
constexpr bool kAddressSanitizer = false;
#endif

// The child: quiet (the libraries print their error stacks on stderr), bounded in CPU time (30 s + 1 s
// per MiB of file) and, but under AddressSanitizer, in address space (what the process had at the fork
// + 2 GiB + 64x the file), so that a library that loops or allocates without end on a hostile file is
// stopped (SIGXCPU, or its allocation fails). Never returns.
[[noreturn]] inline void child_main(int channel, std::uint64_t file_size,
                                    const std::function<void(Mesh&)>& read) {
  const int null = ::open("/dev/null", O_RDWR);
  if (null >= 0) {
    ::dup2(null, 0), ::dup2(null, 1), ::dup2(null, 2);
    if (null > 2) ::close(null);
  }
  const rlim_t seconds = cpu_seconds(file_size);
  const rlimit cpu = {seconds, seconds + 1};
  ::setrlimit(RLIMIT_CPU, &cpu);
  if (!kAddressSanitizer) {
    const rlim_t bytes = rlim_t(address_space_in_use() + (std::uint64_t(2) << 30) +
                                64 * std::min<std::uint64_t>(file_size, std::uint64_t(1) << 36));
    const rlimit space = {bytes, bytes};
    ::setrlimit(RLIMIT_AS, &space);
  }
  Mesh mesh;
  std::string message;
  const egk_status status = run_read(read, mesh, message);
  if (message.size() > kMessageLimit) message.resize(kMessageLimit);
  Header header{kMagic,
                std::int32_t(status),
                message.size(),
                mesh.points.size(),
                mesh.values.size(),
                mesh.tets.size(),
                {mesh.dims[0], mesh.dims[1], mesh.dims[2]}};
  const bool ok = write_all(channel, &header, sizeof header) &&
                  write_all(channel, message.data(), message.size()) &&
                  write_all(channel, mesh.points.data(), mesh.points.size() * sizeof(double)) &&
                  write_all(channel, mesh.values.data(), mesh.values.size() * sizeof(double)) &&
                  write_all(channel, mesh.tets.data(), mesh.tets.size() * sizeof(int64_t));
  ::_exit(ok ? 0 : 3);  // no atexit handlers: the libraries' own clean-up stays in the parent's copy
}

// Reads the child's answer; false when it is cut short or a length is beyond its bound.
inline bool receive(int channel, std::uint64_t file_size, egk_status& status, std::string& message,
                    Mesh& mesh, std::string& refusal, bool& timed_out) {
  const Clock::time_point deadline = Clock::now() + wall_limit(file_size);
  Header header;
  if (!read_all(channel, &header, sizeof header, deadline, timed_out)) return false;
  if (header.magic != kMagic || header.message_size > kMessageLimit) return refusal = "garbled answer", false;
  // Bounds (docs/plugins.md): 3 coordinates come from at least 12 bytes of the file, so the points take at
  // most 2x its size; the tetrahedra of a cell (at most 6 x 32 bytes for a hexahedron from >= 12 bytes of
  // indices or coordinates) at most 16x.
  const unsigned __int128 points_bytes = (unsigned __int128)header.point_doubles * sizeof(double);
  const unsigned __int128 tets_bytes = (unsigned __int128)header.tet_indices * sizeof(int64_t);
  if (points_bytes > 2 * (unsigned __int128)file_size + 4096 ||
      tets_bytes > 16 * (unsigned __int128)file_size + 4096 || header.value_count > header.point_doubles)
    return refusal = "the library gave more data than the file can hold", false;
  status = egk_status(header.status);
  message.resize(header.message_size);
  mesh.points.resize(header.point_doubles);
  mesh.values.resize(header.value_count);
  mesh.tets.resize(header.tet_indices);
  for (int a = 0; a < 3; ++a) mesh.dims[a] = header.dims[a];
  return read_all(channel, &message[0], message.size(), deadline, timed_out) &&
         read_all(channel, mesh.points.data(), mesh.points.size() * sizeof(double), deadline, timed_out) &&
         read_all(channel, mesh.values.data(), mesh.values.size() * sizeof(double), deadline, timed_out) &&
         read_all(channel, mesh.tets.data(), mesh.tets.size() * sizeof(int64_t), deadline, timed_out);
}

inline std::string death_of(int wait_status) {
  if (WIFSIGNALED(wait_status)) {
    const int signal_number = WTERMSIG(wait_status);
    return "signal " + std::to_string(signal_number) + ", " + ::strsignal(signal_number);
  }
  if (WIFEXITED(wait_status)) return "exit status " + std::to_string(WEXITSTATUS(wait_status));
  return "status " + std::to_string(wait_status);
}

// Runs read in a child process; the mesh and status come back through a pipe.
inline egk_status read_in_child(const char* path, const char* library, std::uint64_t file_size,
                                const std::function<void(Mesh&)>& read, Mesh& mesh, std::string& message) {
  int channel[2];
  if (::pipe2(channel, O_CLOEXEC) != 0)
    return egk_plugin_error(EGK_ERROR_IO, "%s: cannot make a pipe: %s", path, std::strerror(errno));
  const pid_t child = ::fork();
  if (child < 0) {
    ::close(channel[0]), ::close(channel[1]);
    return egk_plugin_error(EGK_ERROR_IO, "%s: cannot fork a reader process: %s", path, std::strerror(errno));
  }
  if (child == 0) {
    ::close(channel[0]);
    child_main(channel[1], file_size, read);
  }
  ::close(channel[1]);
  egk_status status = EGK_OK;
  std::string refusal;
  bool complete = false, timed_out = false;
  try {
    complete = receive(channel[0], file_size, status, message, mesh, refusal, timed_out);
  } catch (const std::bad_alloc&) {
    refusal = "out of memory for the library's answer";
  }
  ::close(channel[0]);  // a child still writing gets SIGPIPE
  if (timed_out) {
    ::kill(child, SIGKILL);
    refusal = "no answer within " + std::to_string(wall_limit(file_size).count()) +
              " s: a hostile file, or HDF5/netCDF locked by another thread of this process at the fork";
  }
  int wait_status = 0;
  bool reaped = true;
  while (::waitpid(child, &wait_status, 0) < 0) {
    if (errno == EINTR) continue;
    reaped = false;  // ECHILD: the caller ignores SIGCHLD, so the child was reaped for it
    break;
  }
  // A complete answer counts whatever the exit status (it is checked before use; a checker such as
  // valgrind may set the status after the answer was written); one cut short, or a signal, does not.
  const bool exited = !reaped || WIFEXITED(wait_status);
  if (complete && exited)
    return status == EGK_OK ? EGK_OK : egk_plugin_error(status, "%s: %s", path, message.c_str());
  mesh = Mesh();
  if (!refusal.empty())
    return egk_plugin_error(EGK_ERROR_FORMAT, "%s: the %s library failed on this file (%s)", path, library,
                            refusal.c_str());
  const std::string death = reaped ? death_of(wait_status) : "its exit status is unknown: SIGCHLD is ignored";
  return egk_plugin_error(EGK_ERROR_FORMAT, "%s: the %s library failed on this file (%s)", path, library,
                          death.c_str());
}

// The mesh must be one a reader can hand on: points, a value per point or none, tetrahedra of existing
// points, dimensions that multiply to the point count.
inline egk_status check_mesh(const char* path, const Mesh& mesh) {
  const std::size_t n = mesh.points.size() / 3;
  if (n == 0 || mesh.points.size() % 3 != 0)
    return egk_plugin_error(EGK_ERROR_FORMAT, "%s: the file holds no points", path);
  if (!mesh.values.empty() && mesh.values.size() != n)
    return egk_plugin_error(EGK_ERROR_FORMAT, "%s: %zu values for %zu points", path, mesh.values.size(), n);
  if (mesh.tets.size() % 4 != 0)
    return egk_plugin_error(EGK_ERROR_FORMAT, "%s: a tetrahedron of fewer than 4 points", path);
  for (std::size_t k = 0; k < mesh.tets.size(); ++k)
    if (mesh.tets[k] < 0 || std::uint64_t(mesh.tets[k]) >= n)
      return egk_plugin_error(EGK_ERROR_FORMAT, "%s: tetrahedron %zu has point index %lld outside [0, %zu)",
                              path, k / 4, (long long)mesh.tets[k], n);
  const bool structured = mesh.dims[0] || mesh.dims[1] || mesh.dims[2];
  if (structured && (unsigned __int128)mesh.dims[0] * mesh.dims[1] * mesh.dims[2] != n)
    return egk_plugin_error(EGK_ERROR_FORMAT, "%s: dimensions %llu x %llu x %llu for %zu points", path,
                            (unsigned long long)mesh.dims[0], (unsigned long long)mesh.dims[1],
                            (unsigned long long)mesh.dims[2], n);
  return EGK_OK;
}

}  // namespace detail

// Reads the file with read (which may throw Failure) in a child process, or in this one when
// EGK_READER_IN_PROCESS=1, checks what came back and fills the context.
inline egk_status read_isolated(egk_context context, const char* path, const char* library,
                                std::uint64_t file_size, const std::function<void(Mesh&)>& read) {
  Mesh mesh;
  std::string message;
  const char* in_process = std::getenv("EGK_READER_IN_PROCESS");
  egk_status status;
  if (in_process && std::strcmp(in_process, "1") == 0) {
    status = detail::run_read(read, mesh, message);
    if (status != EGK_OK) return egk_plugin_error(status, "%s: %s", path, message.c_str());
  } else {
    status = detail::read_in_child(path, library, file_size, read, mesh, message);
    if (status != EGK_OK) return status;
  }
  if (const egk_status bad = detail::check_mesh(path, mesh)) return bad;
  const std::size_t n = mesh.points.size() / 3;
  const std::size_t dims[3] = {std::size_t(mesh.dims[0]), std::size_t(mesh.dims[1]),
                               std::size_t(mesh.dims[2])};
  return egk_read::fill_context(context, mesh.points.data(), mesh.points.data() + 1, mesh.points.data() + 2,
                                n, 3 * sizeof(double), mesh.values, dims, mesh.tets);
}

// The variable asked for: a name, or a 0-based index into names when it is all digits. -1 if none is
// asked; throws an INVALID_ARGUMENT Failure listing the names when it matches none.
inline long find_variable(const char* wanted, const std::vector<std::string>& names, const char* kind) {
  if (!wanted || !*wanted) return -1;
  for (std::size_t k = 0; k < names.size(); ++k)
    if (names[k] == wanted) return long(k);
  bool digits = std::strlen(wanted) <= 9;
  for (const char* c = wanted; *c; ++c) digits = digits && *c >= '0' && *c <= '9';
  if (digits && std::strtoul(wanted, nullptr, 10) < names.size())
    return long(std::strtoul(wanted, nullptr, 10));
  std::string list;
  for (const auto& name : names) list += (list.empty() ? "" : ", ") + egk_read::printable(name);
  fail(EGK_ERROR_INVALID_ARGUMENT, "no " + std::string(kind) + " '" +
                                       egk_read::printable(std::string(wanted)) + "' (the file has " +
                                       (list.empty() ? std::string("none") : list) + "; or a 0-based index)");
}

// A field on cells as the mesh's values: averaged to the points (the mesh keeps its points and cells) or,
// with centers, one point per cell at the mean of its nodes carrying the cell's value (no cells, no
// dimensions: the fit meshes the centres itself).
inline void apply_cell_field(Mesh& mesh, const egk_cells::CellList& cells,
                             const std::vector<double>& cell_values, bool centers) {
  if (cells.size() == 0) fail("the file holds a field on cells but no volume cells");
  if (!centers) {
    mesh.values = egk_cells::average_to_points(mesh.points.size() / 3, mesh.points.data(), cells, mesh.tets,
                                               cell_values);
    return;
  }
  std::vector<double> points;
  egk_cells::cell_centers(mesh.points.data(), cells, points);
  mesh.points = std::move(points);
  mesh.values = cell_values;
  mesh.tets.clear();
  mesh.dims[0] = mesh.dims[1] = mesh.dims[2] = 0;
}

}  // namespace egk_isolated
