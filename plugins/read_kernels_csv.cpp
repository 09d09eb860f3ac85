// Kernel reader plugin: the kernel CSV of the csv exporter (exporters/write_csv.cpp) read back, for
// egk_ensemble_load. The header must be the exporter's: the 19 columns
//   id,x,y,z,value,a,b,c,r00,r01,r02,r10,r11,r12,r20,r21,r22,energy,flags
// then optionally amplitude, then optionally coefficient,gx,gy,gz (the first-order terms; without them
// coefficient = value, gradient 0; without amplitude it is 1). Every row must have exactly those columns,
// each a finite number (the flags a whole number in [0, 2^32)), the semi-axes in [1e-100, 1e100] and the
// other numbers within +-1e100; empty lines are skipped. The id column is not checked: rows are kernels in
// file order. The exporter writes %.17g, so every number reads back bit for bit.
//
// The file is untrusted input: only a regular file is read (a FIFO or device would block, a folder has no
// lines), lines are at most 8191 bytes and hold no NUL byte. A refused file gets a message naming it, the
// line and the column; text quoted from the file is cut to 32 characters with non-printable bytes written
// \xNN. Memory: one line, and in egk the kernels handed over, at most one per 38 bytes of the file (the
// shortest row) and never more than 2^27.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdarg>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "egk/egk_plugin.h"
#include "read_common.hpp"

namespace {

constexpr std::size_t kLineBytes = 8192;
constexpr std::size_t kMaxKernels = std::size_t(1) << 27;  // 134 M rows (~40 GB of kernels): beyond, refused
constexpr std::size_t kMinRowBytes = 38;                   // 19 one-character fields, 18 commas, a newline

constexpr int kBaseColumns = 19, kMaxColumns = 24;
constexpr int kFlagsColumn = 18;
const char* const kHeader = "id,x,y,z,value,a,b,c,r00,r01,r02,r10,r11,r12,r20,r21,r22,energy,flags";
const char* const kBaseNames[kBaseColumns] = {"id",  "x",   "y",   "z",      "value", "a",   "b",
                                              "c",   "r00", "r01", "r02",    "r10",   "r11", "r12",
                                              "r20", "r21", "r22", "energy", "flags"};
const char* const kTermNames[4] = {"coefficient", "gx", "gy", "gz"};

// Which optional columns the header has.
struct Layout {
  int columns = 0;    // 0: not a kernel CSV
  int amplitude = 0;  // the column of amplitude, or 0
  int terms = 0;      // the column of coefficient (gx, gy, gz follow), or 0

  const char* name(int c) const {
    if (c < kBaseColumns) return kBaseNames[c];
    if (c == amplitude) return "amplitude";
    return kTermNames[c - terms];
  }
};

// Whether text[n] ends a quoted field (or, with whole_line, a quoted line).
bool quote_ends(const char* text, std::size_t n, bool whole_line) {
  return !text[n] || text[n] == '\n' || text[n] == '\r' || (!whole_line && text[n] == ',');
}

// text up to a line end (and unless whole_line a comma), printable (egk_read::printable).
std::string quote(const char* text, bool whole_line) {
  std::size_t n = 0;
  while (!quote_ends(text, n, whole_line) && n <= egk_read::kQuoteLimit) ++n;
  return egk_read::printable(text, n);
}

class Reader {
 public:
  explicit Reader(const char* path) : path_(path) {}
  ~Reader() {
    if (file_) std::fclose(file_);
  }

  egk_status read(egk_kernel_sink_fn sink, void* sink_data) {
    egk_status status = open();
    if (status != EGK_OK) return status;
    line_.resize(kLineBytes);
    bool got = false;
    if ((status = next_line(got)) != EGK_OK) return status;
    if (!got) return refuse("empty file: not a kernel CSV");
    Layout layout;
    if ((status = header(layout)) != EGK_OK) return status;
    std::size_t kernels = 0;
    while ((status = next_line(got)) == EGK_OK && got) {
      const char* line = line_.data();
      if (line[std::strspn(line, "\r\n")] == '\0') continue;  // an empty line
      if (kernels >= limit_) return refuse("line %zu: more than %zu kernels", line_number_, limit_);
      egk_kernel k;
      if ((status = row(layout, k)) != EGK_OK) return status;
      if ((status = sink(sink_data, &k, 1)) != EGK_OK) return status;
      ++kernels;
    }
    if (status != EGK_OK) return status;
    if (std::ferror(file_)) return refuse("read error: %s", std::strerror(errno));
    if (kernels == 0) return refuse("no kernels after the header");
    return EGK_OK;
  }

 private:
  __attribute__((format(printf, 2, 3))) egk_status refuse(const char* format, ...) {
    va_list args;
    va_start(args, format);
    const egk_status status = failed(EGK_ERROR_FORMAT, format, args);
    va_end(args);
    return status;
  }

  __attribute__((format(printf, 3, 4))) egk_status fail(egk_status status, const char* format, ...) {
    va_list args;
    va_start(args, format);
    status = failed(status, format, args);
    va_end(args);
    return status;
  }

  // Records "path: message" as the error.
  egk_status failed(egk_status status, const char* format, va_list args) {
    char text[1024];
    std::vsnprintf(text, sizeof text, format, args);
    return egk_plugin_error(status, "%s: %s", path_, text);
  }

  // Opens path for reading if it is a regular file, without blocking on a FIFO; the row limit from its size.
  egk_status open() {
    const int descriptor = ::open(path_, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
    if (descriptor < 0) return fail(EGK_ERROR_IO, "cannot open: %s", std::strerror(errno));
    struct stat info;
    if (::fstat(descriptor, &info) != 0 || !S_ISREG(info.st_mode)) {
      ::close(descriptor);
      return fail(EGK_ERROR_IO, "not a regular file (a folder, FIFO or device): give a kernel CSV");
    }
    const int flags = ::fcntl(descriptor, F_GETFL);  // a regular file: plain blocking reads from here on
    if (flags >= 0) ::fcntl(descriptor, F_SETFL, flags & ~O_NONBLOCK);
    file_ = ::fdopen(descriptor, "r");
    if (!file_) {
      const int error = errno;
      ::close(descriptor);
      return fail(EGK_ERROR_IO, "cannot read: %s", std::strerror(error));
    }
    const std::size_t rows = std::size_t(info.st_size) / kMinRowBytes + 1;  // rows the file has room for
    limit_ = rows < kMaxKernels ? rows : kMaxKernels;
    return EGK_OK;
  }

  // Reads the next line (with its newline) into line_; got = false at the end of the file.
  egk_status next_line(bool& got) {
    ++line_number_;
    std::size_t length = 0;
    int commas = 0;
    for (int c; (c = getc_unlocked(file_)) != EOF;) {
      if (c == '\0')
        return refuse("line %zu, column %d: a NUL byte (\\x00): not a kernel CSV", line_number_, commas + 1);
      if (length + 1 == kLineBytes)
        return refuse("line %zu, column %d: the line is longer than %zu bytes: not a kernel CSV",
                      line_number_, commas + 1, kLineBytes - 1);
      line_[length++] = char(c);
      commas += c == ',';
      if (c == '\n') break;
    }
    line_[length] = '\0';
    got = length > 0;
    return EGK_OK;
  }

  // The header: the 19 base columns, then ",amplitude" and ",coefficient,gx,gy,gz", each optional.
  egk_status header(Layout& layout) {
    static const char amplitude[] = ",amplitude", terms[] = ",coefficient,gx,gy,gz";
    const char* line = line_.data();
    const std::size_t base = std::strlen(kHeader);
    if (std::strncmp(line, kHeader, base) == 0) {
      const char* rest = line + base;
      layout.columns = kBaseColumns;
      if (std::strncmp(rest, amplitude, sizeof amplitude - 1) == 0)
        rest += sizeof amplitude - 1, layout.amplitude = layout.columns++;
      if (std::strncmp(rest, terms, sizeof terms - 1) == 0)
        rest += sizeof terms - 1, layout.terms = layout.columns, layout.columns += 4;
      if (rest[std::strspn(rest, "\r\n")] != '\0') layout.columns = 0;
    }
    if (layout.columns != 0) return EGK_OK;
    return refuse(
        "line 1: not a kernel CSV: the header must be %s[,amplitude][,coefficient,gx,gy,gz], found \"%s\"",
        kHeader, quote(line, true).c_str());
  }

  // Why column c's number is refused, or nullptr.
  static const char* out_of_range(int c, double v) {
    if (!std::isfinite(v)) return "is not a finite number";
    if (c >= 5 && c <= 7 && !(v >= 1e-100 && v <= 1e100)) return "is a semi-axis outside [1e-100, 1e100]";
    if (std::fabs(v) > 1e100) return "is beyond +-1e100";
    return nullptr;
  }

  // The flags column: a whole number in [0, 2^32).
  static bool parse_flags(const char* text, char** end, std::uint32_t& flags) {
    *end = const_cast<char*>(text);
    if (*text < '0' || *text > '9') return false;
    errno = 0;
    const unsigned long long v = std::strtoull(text, end, 10);
    if (errno != 0 || v > UINT32_MAX) return false;
    flags = std::uint32_t(v);
    return true;
  }

  // One data row of layout.columns columns into k.
  egk_status row(const Layout& layout, egk_kernel& k) {
    double field[kMaxColumns] = {0};
    std::uint32_t flags = 0;
    const char* cursor = line_.data();
    for (int c = 0; c < layout.columns; ++c) {
      char* end = nullptr;
      bool ok;
      const char* why = "is not a number";
      if (c == kFlagsColumn) {
        ok = parse_flags(cursor, &end, flags);
        why = "is not a whole number in [0, 4294967295]";
      } else {
        field[c] = std::strtod(cursor, &end);
        ok = end != cursor;
        if (ok && (why = out_of_range(c, field[c])) != nullptr) ok = false;
        if (!why) why = "is not a number";
      }
      const bool last = c + 1 == layout.columns;
      if (ok && !(last ? end[std::strspn(end, "\r\n")] == '\0' : *end == ',')) {
        ok = false;
        why = last ? "is followed by more text (too many columns?)" : "is not followed by a comma";
      }
      if (!ok)
        return refuse("line %zu, column %d (%s): \"%s\" %s", line_number_, c + 1, layout.name(c),
                      quote(cursor, false).c_str(), why);
      cursor = end + 1;
    }
    k = egk_kernel{};
    k.struct_size = sizeof k;
    for (int a = 0; a < 3; ++a) k.center[a] = field[1 + a], k.axes[a] = field[5 + a];
    k.value = field[4];
    for (int e = 0; e < 9; ++e) k.rotation[e] = field[8 + e];
    k.energy = field[17];
    k.flags = flags;
    k.amplitude = layout.amplitude ? field[layout.amplitude] : 1.0;
    k.coefficient = layout.terms ? field[layout.terms] : k.value;
    for (int a = 0; a < 3; ++a) k.gradient[a] = layout.terms ? field[layout.terms + 1 + a] : 0.0;
    return EGK_OK;
  }

  const char* path_;
  std::FILE* file_ = nullptr;
  std::vector<char> line_;
  std::size_t line_number_ = 0, limit_ = 0;
};

egk_status read_kernels_csv(const char* path, const egk_load_options* options, egk_kernel_sink_fn sink,
                            void* sink_data) {
  (void)options;
  try {
    return Reader(path).read(sink, sink_data);
  } catch (const std::bad_alloc&) {
    return egk_plugin_error(EGK_ERROR_OUT_OF_MEMORY, "%s: out of memory while reading", path);
  }
}

const egk_kernel_reader_desc kKernelReaders[] = {
    {"csv", "csv",
     "kernel CSV of the csv exporter: id,x,y,z,value,a,b,c,R row-major,energy,flags[,amplitude]"
     "[,coefficient,gx,gy,gz]",
     read_kernels_csv}};

}  // namespace

EGK_READER_PLUGIN(kernel_reader_plugin, "csv_kernels_reader", kKernelReaders)
