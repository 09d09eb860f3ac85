/* The kernel CSV of the csv exporter, read back for --kernels (egk eval, egk render).
 *
 * The file is untrusted input: only a regular file is read (a FIFO or device would block, a folder has no
 * lines); the header must be the exporter's (19 columns, then optionally amplitude, then optionally
 * coefficient,gx,gy,gz: the first-order terms; without them coefficient = value, gradient 0); every row must
 * have exactly those columns, each a finite number (the flags a whole number in [0, 2^32)), the semi-axes in
 * [1e-100, 1e100] and the other numbers within +-1e100. A refused file gets a message naming its line
 * and column; text quoted from the file is cut to 32 characters with non-printable bytes written \xNN.
 * Memory stays proportional to the file's size: the kernel array never holds more rows than the file
 * has room for. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "kernel_csv.h"

enum { LINE_BYTES = 8192, QUOTE_CHARS = 32 };
#define MAX_KERNELS ((size_t)1 << 27) /* 134 M rows (~30 GB of kernels): beyond, refused */
#define MIN_ROW_BYTES 38              /* 19 one-character fields, 18 commas, a newline */

static const char* const header_names =
    "id,x,y,z,value,a,b,c,r00,r01,r02,r10,r11,r12,r20,r21,r22,energy,flags";
enum { BASE_COLUMNS = 19, MAX_COLUMNS = 24 };
static const char* const base_names[BASE_COLUMNS] = {"id",  "x",   "y",   "z",      "value", "a",   "b",
                                                     "c",   "r00", "r01", "r02",    "r10",   "r11", "r12",
                                                     "r20", "r21", "r22", "energy", "flags"};
static const char* const term_names[4] = {"coefficient", "gx", "gy", "gz"};

/* Which optional columns the header has. */
typedef struct layout {
  int columns;   /* 0: not a kernel CSV */
  int amplitude; /* the column of amplitude, or 0 */
  int terms;     /* the column of coefficient (gx, gy, gz follow), or 0 */
} layout;

static const char* column_name(const layout* l, int c) {
  if (c < BASE_COLUMNS) return base_names[c];
  if (c == l->amplitude) return "amplitude";
  return term_names[c - l->terms];
}

typedef struct reader {
  const char* path;
  char* message; /* the caller's buffer */
  size_t message_size;
} reader;

static void refuse(const reader* r, const char* format, ...) {
  if (!r->message || r->message_size == 0) return;
  int used = snprintf(r->message, r->message_size, "%s: ", r->path);
  if (used < 0 || (size_t)used >= r->message_size) return;
  va_list args;
  va_start(args, format);
  vsnprintf(r->message + used, r->message_size - (size_t)used, format, args);
  va_end(args);
}

/* Whether text[n] ends a quoted field (or, with whole_line, a quoted line). */
static int quote_ends(const char* text, size_t n, int whole_line) {
  return !text[n] || text[n] == '\n' || text[n] == '\r' || (!whole_line && text[n] == ',');
}

/* text (up to a line end, and unless whole_line a comma) as a quotable string: at most QUOTE_CHARS
 * characters, each non-printable byte as \xNN, "..." when cut. out needs 4 * QUOTE_CHARS + 4 bytes. */
static void quote(const char* text, int whole_line, char* out) {
  size_t n = 0, used = 0;
  for (; !quote_ends(text, n, whole_line) && n < QUOTE_CHARS; ++n) {
    const unsigned char c = (unsigned char)text[n];
    if (c >= 0x20 && c < 0x7f && c != '\\' && c != '"')
      out[used++] = (char)c;
    else
      used += (size_t)sprintf(out + used, "\\x%02X", c);
  }
  strcpy(out + used, quote_ends(text, n, whole_line) ? "" : "...");
}

/* Opens path for reading if it is a regular file, without blocking on a FIFO; its size in *size. */
static FILE* open_regular(const reader* r, off_t* size) {
  const int descriptor = open(r->path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (descriptor < 0) {
    refuse(r, "cannot open: %s", strerror(errno));
    return NULL;
  }
  struct stat info;
  if (fstat(descriptor, &info) != 0 || !S_ISREG(info.st_mode)) {
    refuse(r, "not a regular file (a folder, FIFO or device): give a kernel CSV");
    close(descriptor);
    return NULL;
  }
  FILE* file = fdopen(descriptor, "r");
  if (!file) {
    refuse(r, "cannot read: %s", strerror(errno));
    close(descriptor);
    return NULL;
  }
  *size = info.st_size;
  return file;
}

/* Reads one line (with its newline) into line (LINE_BYTES); 1 if a line was read, 0 at the end of the
 * file, -1 (with a message) if it is too long or holds a NUL byte. */
static int read_line(const reader* r, FILE* file, char* line, size_t line_number) {
  size_t length = 0;
  int commas = 0;
  for (int c; (c = getc_unlocked(file)) != EOF;) {
    if (c == '\0') {
      refuse(r, "line %zu, column %d: a NUL byte (\\x00): not a kernel CSV", line_number, commas + 1);
      return -1;
    }
    if (length + 1 == LINE_BYTES) {
      refuse(r, "line %zu, column %d: the line is longer than %d bytes: not a kernel CSV", line_number,
             commas + 1, LINE_BYTES - 1);
      return -1;
    }
    line[length++] = (char)c;
    commas += c == ',';
    if (c == '\n') break;
  }
  line[length] = '\0';
  return length > 0;
}

/* The header: the 19 base columns, then ",amplitude" and ",coefficient,gx,gy,gz", each optional, nothing
 * more. columns 0 with a message if it is not that. */
static layout header_layout(const reader* r, const char* line) {
  static const char amplitude_text[] = ",amplitude", terms_text[] = ",coefficient,gx,gy,gz";
  const size_t base = strlen(header_names);
  layout l = {0, 0, 0};
  if (strncmp(line, header_names, base) == 0) {
    const char* rest = line + base;
    l.columns = BASE_COLUMNS;
    if (strncmp(rest, amplitude_text, sizeof amplitude_text - 1) == 0)
      rest += sizeof amplitude_text - 1, l.amplitude = l.columns++;
    if (strncmp(rest, terms_text, sizeof terms_text - 1) == 0)
      rest += sizeof terms_text - 1, l.terms = l.columns, l.columns += 4;
    if (rest[strspn(rest, "\r\n")] != '\0') l.columns = 0;
  }
  if (l.columns == 0) {
    char quoted[4 * QUOTE_CHARS + 4];
    quote(line, 1, quoted);
    refuse(r,
           "line 1: not a kernel CSV: the header must be %s[,amplitude][,coefficient,gx,gy,gz], found \"%s\"",
           header_names, quoted);
  }
  return l;
}

/* The flags column: a whole number in [0, 2^32). */
static int parse_flags(const char* text, char** end, uint32_t* flags) {
  *end = (char*)text;
  if (*text < '0' || *text > '9') return 0;
  errno = 0;
  const unsigned long long v = strtoull(text, end, 10);
  if (errno != 0 || v > UINT32_MAX) return 0;
  *flags = (uint32_t)v;
  return 1;
}

/* Why column c's number is refused, or NULL. */
static const char* out_of_range(int c, double v) {
  if (!isfinite(v)) return "is not a finite number";
  if (c >= 5 && c <= 7 && !(v >= 1e-100 && v <= 1e100)) return "is a semi-axis outside [1e-100, 1e100]";
  if (fabs(v) > 1e100) return "is beyond +-1e100";
  return NULL;
}

/* Parses one data row of `columns` columns into k; 0 with a message naming line and column. */
static int parse_row(const reader* r, const char* line, size_t line_number, const layout* l, egk_kernel* k) {
  const int columns = l->columns;
  double field[MAX_COLUMNS] = {0};
  uint32_t flags = 0;
  const char* cursor = line;
  for (int c = 0; c < columns; ++c) {
    char* end = NULL;
    int ok;
    const char* why = "is not a number";
    if (c == 18) {
      ok = parse_flags(cursor, &end, &flags);
      why = "is not a whole number in [0, 4294967295]";
    } else {
      errno = 0;
      field[c] = strtod(cursor, &end);
      ok = end != cursor;
      if (ok && (why = out_of_range(c, field[c])) != NULL) ok = 0;
      if (!why) why = "is not a number";
    }
    const char separator = c + 1 < columns ? ',' : '\0';
    if (ok && !(separator ? *end == ',' : end[strspn(end, "\r\n")] == '\0')) {
      ok = 0;
      why = separator ? "is not followed by a comma" : "is followed by more text (too many columns?)";
    }
    if (!ok) {
      char quoted[4 * QUOTE_CHARS + 4];
      quote(cursor, 0, quoted);
      refuse(r, "line %zu, column %d (%s): \"%s\" %s", line_number, c + 1, column_name(l, c), quoted, why);
      return 0;
    }
    cursor = end + 1;
  }
  memset(k, 0, sizeof *k);
  k->struct_size = sizeof *k;
  for (int a = 0; a < 3; ++a) k->center[a] = field[1 + a], k->axes[a] = field[5 + a];
  k->value = field[4];
  for (int e = 0; e < 9; ++e) k->rotation[e] = field[8 + e];
  k->energy = field[17];
  k->flags = flags;
  k->amplitude = l->amplitude ? field[l->amplitude] : 1.0;
  k->coefficient = l->terms ? field[l->terms] : k->value;
  for (int a = 0; a < 3; ++a) k->gradient[a] = l->terms ? field[l->terms + 1 + a] : 0.0;
  return 1;
}

/* Grows *kernels to hold one more than n, never beyond limit rows; 0 with a message. */
static int make_room(const reader* r, egk_kernel** kernels, size_t* capacity, size_t n, size_t limit,
                     size_t line_number) {
  if (n < *capacity) return 1;
  if (n >= limit) {
    refuse(r, "line %zu: more than %zu kernels", line_number, limit);
    return 0;
  }
  size_t grown = *capacity ? 2 * *capacity : 1024;
  if (grown > limit) grown = limit;
  egk_kernel* bigger = realloc(*kernels, grown * sizeof **kernels);
  if (!bigger) {
    refuse(r, "line %zu: out of memory for %zu kernels", line_number, grown);
    return 0;
  }
  *kernels = bigger, *capacity = grown;
  return 1;
}

egk_kernel* read_kernel_csv_message(const char* path, size_t* count, char* message, size_t message_size) {
  const reader r = {path, message, message_size};
  if (message && message_size) message[0] = '\0';
  *count = 0;
  off_t size = 0;
  FILE* file = open_regular(&r, &size);
  if (!file) return NULL;
  char* line = malloc(LINE_BYTES);
  egk_kernel* kernels = NULL;
  size_t n = 0, capacity = 0, line_number = 1;
  layout columns = {0, 0, 0};
  int status = line ? read_line(&r, file, line, 1) : -1;
  if (!line) refuse(&r, "out of memory");
  if (status == 0) refuse(&r, "empty file: not a kernel CSV");
  if (status == 1) columns = header_layout(&r, line);
  /* Rows the file has room for: the array is never bigger. */
  size_t limit = (size_t)size / MIN_ROW_BYTES + 1;
  if (limit > MAX_KERNELS) limit = MAX_KERNELS;
  int ok = columns.columns != 0;
  while (ok && (status = read_line(&r, file, line, ++line_number)) == 1) {
    if (line[strspn(line, "\r\n")] == '\0') continue; /* an empty line */
    ok = make_room(&r, &kernels, &capacity, n, limit, line_number) &&
         parse_row(&r, line, line_number, &columns, &kernels[n]);
    n += ok;
  }
  if (ok && status < 0) ok = 0;
  if (ok && ferror(file)) ok = 0, refuse(&r, "read error: %s", strerror(errno));
  fclose(file);
  free(line);
  if (ok && n == 0) ok = 0, refuse(&r, "no kernels after the header");
  if (!ok) {
    free(kernels);
    return NULL;
  }
  *count = n;
  return kernels;
}

egk_kernel* read_kernel_csv(const char* path, size_t* count) {
  char message[1024];
  egk_kernel* kernels = read_kernel_csv_message(path, count, message, sizeof message);
  if (!kernels) fprintf(stderr, "egk: %s\n", message);
  return kernels;
}
