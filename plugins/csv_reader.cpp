// Reader plugin: CSV points "x,y,z[,value]" with a header line naming the columns.
// Columns are found by name (case-insensitive): x, y, z; the value column is options->variable (a
// name or 0-based column index), else a column named "value", else the first other column, else none.
// Lines that are empty or start with '#' are skipped.
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include "egk/egk_plugin.h"
#include "file_bytes.hpp"

namespace {

std::string trim(const std::string& text) {
  std::size_t begin = 0, end = text.size();
  while (begin < end && std::isspace(static_cast<unsigned char>(text[begin]))) ++begin;
  while (end > begin && std::isspace(static_cast<unsigned char>(text[end - 1]))) --end;
  std::string out = text.substr(begin, end - begin);
  if (out.size() >= 2 && out.front() == '"' && out.back() == '"') out = out.substr(1, out.size() - 2);
  return out;
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> fields;
  std::size_t begin = 0;
  for (;;) {
    const std::size_t comma = line.find(',', begin);
    fields.push_back(
        trim(line.substr(begin, comma == std::string::npos ? std::string::npos : comma - begin)));
    if (comma == std::string::npos) break;
    begin = comma + 1;
  }
  return fields;
}

std::string lower(std::string text) {
  for (char& c : text) c = char(std::tolower(static_cast<unsigned char>(c)));
  return text;
}

int find_column(const std::vector<std::string>& header, const std::string& name) {
  for (std::size_t k = 0; k < header.size(); ++k)
    if (lower(header[k]) == name) return int(k);
  return -1;
}

egk_status read_csv(egk_context context, const char* path, const egk_read_options* options) {
  std::vector<unsigned char> bytes;
  egk_status status = egk_plugins::read_file_bytes(path, bytes);
  if (status != EGK_OK) return status;
  const std::string text(bytes.begin(), bytes.end());

  std::vector<std::string> header;
  int column[3] = {-1, -1, -1}, value_column = -1;
  std::vector<double> xs, ys, zs, values;
  std::size_t line_number = 0, begin = 0;
  while (begin < text.size()) {
    std::size_t end = text.find('\n', begin);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(begin, end - begin);
    begin = end + 1;
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string stripped = trim(line);
    if (stripped.empty() || stripped[0] == '#') continue;
    const std::vector<std::string> fields = split(line);
    if (header.empty()) {
      header = fields;
      for (int axis = 0; axis < 3; ++axis) {
        column[axis] = find_column(header, std::string(1, char('x' + axis)));
        if (column[axis] < 0)
          return egk_plugin_error(EGK_ERROR_FORMAT, "%s: line %zu: the header has no column '%c' (got '%s')",
                                  path, line_number, char('x' + axis), stripped.c_str());
      }
      const char* variable = options ? options->variable : nullptr;
      if (variable) {
        value_column = find_column(header, lower(variable));
        char* tail = nullptr;
        const long index = std::strtol(variable, &tail, 10);
        if (value_column < 0 && tail != variable && *tail == '\0' && index >= 0 &&
            index < long(header.size()))
          value_column = int(index);
        if (value_column < 0)
          return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT, "%s: no column '%s'", path, variable);
      } else {
        value_column = find_column(header, "value");
        for (std::size_t k = 0; value_column < 0 && k < header.size(); ++k)
          if (int(k) != column[0] && int(k) != column[1] && int(k) != column[2]) value_column = int(k);
      }
      continue;
    }
    if (fields.size() != header.size())
      return egk_plugin_error(EGK_ERROR_FORMAT, "%s: line %zu has %zu fields, the header has %zu", path,
                              line_number, fields.size(), header.size());
    double row[4];
    const int wanted[4] = {column[0], column[1], column[2], value_column};
    for (int k = 0; k < 4; ++k) {
      if (wanted[k] < 0) continue;
      const std::string& field = fields[wanted[k]];
      char* tail = nullptr;
      errno = 0;
      row[k] = std::strtod(field.c_str(), &tail);
      if (field.empty() || *tail != '\0')
        return egk_plugin_error(EGK_ERROR_FORMAT, "%s: line %zu, column '%s': '%s' is not a number", path,
                                line_number, header[wanted[k]].c_str(), field.c_str());
    }
    xs.push_back(row[0]);
    ys.push_back(row[1]);
    zs.push_back(row[2]);
    if (value_column >= 0) values.push_back(row[3]);
  }
  if (header.empty()) return egk_plugin_error(EGK_ERROR_FORMAT, "%s: no header line", path);
  status = egk_context_set_points(context, xs.data(), ys.data(), zs.data(), xs.size(), sizeof(double),
                                  EGK_ARRAY_COPY);
  if (status == EGK_OK && value_column >= 0)
    status = egk_context_set_values(context, values.data(), values.size(), sizeof(double), EGK_ARRAY_COPY);
  return status;
}

const egk_reader_desc kReaders[] = {
    {"csv", "csv;txt", "CSV points x,y,z[,value] with a header line", read_csv}};
const egk_plugin_desc kPlugin = {EGK_PLUGIN_ABI_VERSION, "csv_reader", 1, kReaders, 0, nullptr};

}  // namespace

extern "C" EGK_PLUGIN_EXPORT const egk_plugin_desc* egk_plugin_entry(void) {
  return &kPlugin;
}
