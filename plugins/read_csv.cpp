// Reader plugin: CSV points "x,y,z[,value]" with a header line naming the columns.
// Columns are found by name (case-insensitive): x, y, z; the value column is options->variable (a
// name or 0-based column index), else a column named "value", else the first other column, else none.
// Lines that are empty or start with '#' are skipped. Lines end with "\n", "\r\n" or a lone "\r"; a
// UTF-8 byte-order mark at the start is skipped; UTF-16 text is refused by name.
//
// Memory: the file's bytes, then one row of doubles per data line (3 or 4 doubles, 24 or 32 bytes, from a
// line of at least 6 or 8 bytes: at most 4x the file), grown as rows are read (std::vector's growth may
// hold up to twice that while it moves); the bytes are freed before the rows are copied into the context.
// Peak: under 10x the file size, whatever the file holds.
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "egk/egk_plugin.h"
#include "read_common.hpp"

namespace {

using egk_read::printable;

std::string quoted(std::string_view text) {
  return printable(text.data(), text.size());
}

// The lines of a text ended by "\n", "\r\n" or a lone "\r", numbered from 1.
class Lines {
 public:
  explicit Lines(std::string_view text) : text_(text) {}
  bool next(std::string_view& line) {
    if (pos_ >= text_.size()) return false;
    std::size_t end = pos_;
    while (end < text_.size() && text_[end] != '\n' && text_[end] != '\r') ++end;
    line = text_.substr(pos_, end - pos_);
    pos_ = end + 1;
    if (end < text_.size() && text_[end] == '\r' && pos_ < text_.size() && text_[pos_] == '\n') ++pos_;
    ++number_;
    return true;
  }
  std::size_t number() const { return number_; }

 private:
  std::string_view text_;
  std::size_t pos_ = 0, number_ = 0;
};

std::string_view trim(std::string_view text) {
  std::size_t begin = 0, end = text.size();
  while (begin < end && std::isspace(static_cast<unsigned char>(text[begin]))) ++begin;
  while (end > begin && std::isspace(static_cast<unsigned char>(text[end - 1]))) --end;
  text = text.substr(begin, end - begin);
  if (text.size() >= 2 && text.front() == '"' && text.back() == '"') text = text.substr(1, text.size() - 2);
  return text;
}

void split(std::string_view line, std::vector<std::string_view>& fields) {
  fields.clear();
  std::size_t begin = 0;
  for (;;) {
    const std::size_t comma = line.find(',', begin);
    fields.push_back(trim(line.substr(begin, comma == std::string_view::npos ? line.npos : comma - begin)));
    if (comma == std::string_view::npos) break;
    begin = comma + 1;
  }
}

bool same_name(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t k = 0; k < a.size(); ++k)
    if (std::tolower(static_cast<unsigned char>(a[k])) != std::tolower(static_cast<unsigned char>(b[k])))
      return false;
  return true;
}

struct Columns {
  std::vector<std::string> names;
  int axis[3] = {-1, -1, -1};
  int value = -1;

  int find(std::string_view name) const {
    for (std::size_t k = 0; k < names.size(); ++k)
      if (same_name(names[k], name)) return int(k);
    return -1;
  }
};

egk_status read_header(const char* path, std::size_t line_number, std::string_view line,
                       const std::vector<std::string_view>& fields, const char* variable, Columns& columns) {
  if (line.find('\0') != std::string_view::npos)
    return egk_plugin_error(EGK_ERROR_FORMAT,
                            "%s: line %zu: the header holds a NUL byte (not CSV text): '%s'", path,
                            line_number, quoted(line).c_str());
  columns.names.assign(fields.begin(), fields.end());
  for (int axis = 0; axis < 3; ++axis) {
    static const char kAxes[] = "xyz";
    columns.axis[axis] = columns.find(std::string_view(kAxes + axis, 1));
    if (columns.axis[axis] < 0)
      return egk_plugin_error(EGK_ERROR_FORMAT, "%s: line %zu: the header has no column '%c' (got '%s')",
                              path, line_number, char('x' + axis), quoted(trim(line)).c_str());
  }
  if (variable) {
    columns.value = columns.find(variable);
    char* tail = nullptr;
    errno = 0;
    const long index = std::strtol(variable, &tail, 10);
    if (columns.value < 0 && tail != variable && *tail == '\0' && errno == 0 && index >= 0 &&
        std::size_t(index) < columns.names.size())
      columns.value = int(index);
    if (columns.value < 0)
      return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT, "%s: no column '%s'", path, variable);
    return EGK_OK;
  }
  columns.value = columns.find("value");
  for (std::size_t k = 0; columns.value < 0 && k < columns.names.size(); ++k)
    if (int(k) != columns.axis[0] && int(k) != columns.axis[1] && int(k) != columns.axis[2])
      columns.value = int(k);
  return EGK_OK;
}

// The whole field must be a number: "1\0x" or "1 2" are not.
bool parse_number(std::string_view field, double& value) {
  if (field.empty()) return false;
  const std::string text(field);
  char* tail = nullptr;
  value = std::strtod(text.c_str(), &tail);
  return tail == text.c_str() + text.size();
}

egk_status read_row(const char* path, std::size_t line_number, const std::vector<std::string_view>& fields,
                    const Columns& columns, std::vector<double>& rows) {
  if (fields.size() != columns.names.size())
    return egk_plugin_error(EGK_ERROR_FORMAT, "%s: line %zu has %zu fields, the header has %zu", path,
                            line_number, fields.size(), columns.names.size());
  const int wanted[4] = {columns.axis[0], columns.axis[1], columns.axis[2], columns.value};
  for (int k = 0; k < 4; ++k) {
    if (wanted[k] < 0) continue;
    double value = 0.0;
    if (!parse_number(fields[wanted[k]], value))
      return egk_plugin_error(EGK_ERROR_FORMAT, "%s: line %zu, column '%s': '%s' is not a number", path,
                              line_number, quoted(columns.names[wanted[k]]).c_str(),
                              quoted(fields[wanted[k]]).c_str());
    rows.push_back(value);
  }
  return EGK_OK;
}

// Strips a UTF-8 byte-order mark; refuses text that starts with a UTF-16 one.
egk_status check_encoding(const char* path, std::string_view& text) {
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  const bool utf16 = text.substr(0, 2) == "\xFF\xFE" || text.substr(0, 2) == "\xFE\xFF";
  if (utf16)
    return egk_plugin_error(EGK_ERROR_FORMAT, "%s: the text is UTF-16 (byte-order mark %s); save it as UTF-8",
                            path, printable(text.data(), 2).c_str());
  return EGK_OK;
}

// Parses text into rows of x, y, z[, value] (width 3 or 4 doubles per row).
egk_status parse(const char* path, std::string_view text, const char* variable, Columns& columns,
                 std::vector<double>& rows) {
  egk_status status = check_encoding(path, text);
  if (status != EGK_OK) return status;
  Lines lines(text);
  std::string_view line;
  std::vector<std::string_view> fields;
  bool have_header = false;
  while (lines.next(line)) {
    const std::string_view stripped = trim(line);
    if (stripped.empty() || stripped[0] == '#') continue;
    split(line, fields);
    status = have_header ? read_row(path, lines.number(), fields, columns, rows)
                         : read_header(path, lines.number(), line, fields, variable, columns);
    if (status != EGK_OK) return status;
    have_header = true;
  }
  if (!have_header) return egk_plugin_error(EGK_ERROR_FORMAT, "%s: no header line", path);
  return EGK_OK;
}

egk_status read_csv_file(egk_context context, const char* path, const egk_read_options* options) {
  if (const egk_status refused = egk_read::refuse_steps_and_cell_data(path, options, "CSV")) return refused;
  Columns columns;
  std::vector<double> rows;
  {
    std::vector<unsigned char> bytes;
    egk_status status = egk_read::read_file_bytes(path, bytes);
    if (status != EGK_OK) return status;
    const std::string_view text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    status = parse(path, text, options ? options->variable : nullptr, columns, rows);
    if (status != EGK_OK) return status;
  }  // the file's bytes are freed here, before the rows are copied into the context
  const std::size_t width = columns.value >= 0 ? 4 : 3, n = rows.size() / width;
  // Column k of the rows (no pointer arithmetic on an empty vector's null data()).
  auto column = [&](std::size_t k) { return rows.empty() ? nullptr : rows.data() + k; };
  egk_status status = egk_context_set_points(context, column(0), column(1), column(2), n,
                                             width * sizeof(double), EGK_ARRAY_COPY);
  if (status == EGK_OK && columns.value >= 0)
    status = egk_context_set_values(context, column(3), n, width * sizeof(double), EGK_ARRAY_COPY);
  return status;
}

egk_status read_csv(egk_context context, const char* path, const egk_read_options* options) {
  return egk_read::guarded_read(read_csv_file, context, path, options);
}

const egk_reader_desc kReaders[] = {
    {"csv", "csv;txt", "CSV points x,y,z[,value] with a header line", read_csv}};

}  // namespace

EGK_READER_PLUGIN(reader_plugin, "csv_reader", kReaders)
