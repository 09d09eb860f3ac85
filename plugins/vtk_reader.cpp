// Reader plugin: legacy VTK files (ASCII or BINARY big-endian, file versions up to 5.1):
// STRUCTURED_GRID (dimensions -> the cells topology), UNSTRUCTURED_GRID (tetrahedra used as given; voxels
// and hexahedra split into 5 tetrahedra, wedges into 3, pyramids into 2; other cells contribute their
// points only), POLYDATA (points). POINT_DATA SCALARS give the
// values: options->variable names one, else the first. Anything else is a clear FORMAT error.
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "egk/egk_plugin.h"
#include "file_bytes.hpp"

namespace {

struct Failure {
  egk_status status;
  std::string message;
};

class Parser {
 public:
  Parser(const std::vector<unsigned char>& bytes, const char* path) : bytes_(bytes), path_(path) {}
  bool binary = false;
  int version_major = 0, version_minor = 0;

  [[noreturn]] void fail(const std::string& what) const {
    throw Failure{EGK_ERROR_FORMAT, path_ + ": line " + std::to_string(line_) + ": " + what};
  }
  bool at_end() {
    skip_space();
    return pos_ >= bytes_.size();
  }
  // The rest of the current line (without the newline).
  std::string line() {
    std::string text;
    while (pos_ < bytes_.size() && bytes_[pos_] != '\n') text += char(bytes_[pos_++]);
    if (pos_ < bytes_.size()) ++pos_, ++line_;
    if (!text.empty() && text.back() == '\r') text.pop_back();
    return text;
  }
  std::string token() {
    skip_space();
    std::string text;
    while (pos_ < bytes_.size() && !std::isspace(bytes_[pos_])) text += char(bytes_[pos_++]);
    if (text.empty()) fail("unexpected end of file");
    return text;
  }
  long long integer() {
    const std::string t = token();
    char* end = nullptr;
    const long long value = std::strtoll(t.c_str(), &end, 10);
    if (*end != '\0') fail("'" + t + "' is not an integer");
    return value;
  }
  // A count of items the file declares: an integer in [0, file size] (every item takes at least a byte),
  // so that no declared size can make a giant allocation or overflow a product.
  std::size_t count() {
    const long long value = integer();
    if (value < 0 || std::uint64_t(value) > bytes_.size())
      fail("count " + std::to_string(value) + " is negative or larger than the file");
    return std::size_t(value);
  }
  // a * b items, refused if more than the file could hold.
  std::size_t times(std::size_t a, std::size_t b) const {
    if (a != 0 && b > bytes_.size() / a) fail("declared sizes exceed the file");
    return a * b;
  }
  // n integers of a VTK data type: each must be a whole number within +-2^53 (exact as a double).
  std::vector<long long> integers(std::size_t n, const std::string& type) {
    std::vector<long long> out;
    out.reserve(n);
    for (double v : numbers(n, type)) {
      if (!(std::abs(v) <= 9007199254740992.0) || v != std::floor(v))
        fail("'" + std::to_string(v) + "' is not an index");
      out.push_back((long long)v);
    }
    return out;
  }
  void end_of_line() {  // after a keyword line's last token, before binary data
    while (pos_ < bytes_.size() && bytes_[pos_] != '\n') {
      if (!std::isspace(bytes_[pos_])) fail("unexpected text after the keyword's arguments");
      ++pos_;
    }
    if (pos_ < bytes_.size()) ++pos_, ++line_;
  }
  // n numbers of a VTK data type, as doubles.
  std::vector<double> numbers(std::size_t n, const std::string& type) {
    if (n > bytes_.size()) fail("declares " + std::to_string(n) + " values, more than the file holds");
    std::vector<double> out(n);
    if (!binary) {
      for (std::size_t i = 0; i < n; ++i) {
        const std::string t = token();
        char* end = nullptr;
        out[i] = std::strtod(t.c_str(), &end);
        if (*end != '\0') fail("'" + t + "' is not a number");
      }
      return out;
    }
    end_of_line();
    const std::size_t size = type_size(type);
    if (pos_ + n * size > bytes_.size())
      fail("binary data of " + std::to_string(n) + " " + type + " runs past the end");
    for (std::size_t i = 0; i < n; ++i, pos_ += size) out[i] = load(bytes_.data() + pos_, type);
    return out;
  }

 private:
  void skip_space() {
    while (pos_ < bytes_.size() && std::isspace(bytes_[pos_])) {
      if (bytes_[pos_] == '\n') ++line_;
      ++pos_;
    }
  }
  std::size_t type_size(const std::string& t) const {
    if (t == "float" || t == "int" || t == "unsigned_int" || t == "vtktypeint32" || t == "vtktypeuint32")
      return 4;
    if (t == "double" || t == "long" || t == "unsigned_long" || t == "vtktypeint64" || t == "vtktypeuint64" ||
        t == "vtkIdType")
      return 8;
    if (t == "short" || t == "unsigned_short") return 2;
    if (t == "char" || t == "unsigned_char" || t == "bit") return 1;
    fail("unknown data type '" + t + "'");
  }
  double load(const unsigned char* p, const std::string& t) const {
    const std::size_t size = type_size(t);
    std::uint64_t raw = 0;
    for (std::size_t k = 0; k < size; ++k) raw = raw << 8 | p[k];  // big endian
    if (t == "float") {
      const std::uint32_t bits = std::uint32_t(raw);
      float f;
      std::memcpy(&f, &bits, 4);
      return f;
    }
    if (t == "double") {
      double d;
      std::memcpy(&d, &raw, 8);
      return d;
    }
    const bool is_signed = t.rfind("unsigned", 0) != 0 && t.find("uint") == std::string::npos;
    if (is_signed && size < 8 && (raw >> (8 * size - 1)) & 1) raw |= ~std::uint64_t(0) << (8 * size);
    return is_signed ? double(std::int64_t(raw)) : double(raw);
  }
  const std::vector<unsigned char>& bytes_;
  std::string path_;
  std::size_t pos_ = 0;
  int line_ = 1;
};

// Cells split into tetrahedra (VTK point order). Hexahedra and voxels: the 5-tetrahedron split of the
// structured grids (one central tetrahedron), which conforms between neighbours of a structured grid but
// not necessarily across the faces of an arbitrary unstructured mesh; wedges: 3; pyramids: 2.
const std::vector<std::array<int, 4>> kTetra = {{0, 1, 2, 3}};
// corner c = di + 2 dj + 4 dk of the structured split; VTK voxels use that order, hexahedra go round.
const std::vector<std::array<int, 4>> kVoxel = {
    {0, 3, 5, 6}, {1, 0, 3, 5}, {2, 0, 3, 6}, {4, 0, 5, 6}, {7, 3, 5, 6}};
const std::vector<std::array<int, 4>> kHexahedron = {
    {0, 2, 5, 7}, {1, 0, 2, 5}, {3, 0, 2, 7}, {4, 0, 5, 7}, {6, 2, 5, 7}};
const std::vector<std::array<int, 4>> kWedge = {{0, 1, 2, 3}, {1, 2, 3, 4}, {2, 3, 4, 5}};
const std::vector<std::array<int, 4>> kPyramid = {{0, 1, 2, 4}, {0, 2, 3, 4}};

struct Dataset {
  std::vector<double> points;  // xyz interleaved
  std::size_t dims[3] = {0, 0, 0};
  std::vector<long long> tets;
  std::vector<double> values;
  std::string value_name;
};

// Cells: legacy "KEY n size" + size ints, or (>= 5.0) "KEY n_offsets n_connectivity" + OFFSETS +
// CONNECTIVITY.
void read_cells(Parser& p, std::vector<long long>& offsets, std::vector<long long>& connectivity) {
  const std::size_t first = p.count(), second = p.count();
  offsets.clear(), connectivity.clear();
  if (p.version_major >= 5) {
    std::string key = p.token(), type = p.token();
    if (key != "OFFSETS") p.fail("expected OFFSETS, got " + key);
    offsets = p.integers(first, type);
    key = p.token(), type = p.token();
    if (key != "CONNECTIVITY") p.fail("expected CONNECTIVITY, got " + key);
    connectivity = p.integers(second, type);
    // The offsets must start at 0, never decrease and end at the connectivity's size.
    if (offsets.empty() || offsets.front() != 0 || std::uint64_t(offsets.back()) != connectivity.size())
      p.fail("OFFSETS must start at 0 and end at the CONNECTIVITY size");
    for (std::size_t c = 1; c < offsets.size(); ++c)
      if (offsets[c] < offsets[c - 1]) p.fail("OFFSETS decrease at cell " + std::to_string(c));
  } else {
    const std::vector<long long> flat = p.integers(second, "int");
    offsets.push_back(0);
    for (std::size_t i = 0, c = 0; c < first; ++c) {
      if (i >= flat.size()) p.fail("CELLS list shorter than declared");
      const long long k = flat[i++];
      if (k < 0 || std::uint64_t(k) > flat.size() - i) p.fail("CELLS list shorter than declared");
      for (long long j = 0; j < k; ++j) connectivity.push_back(flat[i++]);
      offsets.push_back((long long)connectivity.size());
    }
  }
}

// One attribute of POINT_DATA / CELL_DATA with `count` tuples; keeps the chosen point scalars.
void read_attribute(Parser& p, const std::string& key, std::size_t count, bool point_data, const char* wanted,
                    Dataset& data) {
  if (key == "SCALARS") {
    const std::string name = p.token(), type = p.token();
    // optional component count, then LOOKUP_TABLE
    std::string next = p.token();
    long long components = 1;
    if (next != "LOOKUP_TABLE") {
      components = std::strtoll(next.c_str(), nullptr, 10);
      if (components < 1 || components > 4) p.fail("SCALARS component count must be 1 to 4");
      next = p.token();
    }
    if (next != "LOOKUP_TABLE") p.fail("expected LOOKUP_TABLE after SCALARS " + name);
    p.token();  // table name
    const std::vector<double> values = p.numbers(p.times(count, std::size_t(components)), type);
    const bool take = point_data && data.value_name.empty() && (!wanted || name == wanted);
    if (take) {
      data.values.resize(count);
      for (std::size_t i = 0; i < count; ++i) data.values[i] = values[i * std::size_t(components)];
      data.value_name = name;
    }
  } else if (key == "VECTORS" || key == "NORMALS") {
    p.token();
    p.numbers(p.times(3, count), p.token());
  } else if (key == "TENSORS" || key == "TENSORS6") {
    p.token();
    p.numbers(p.times(key == "TENSORS" ? 9 : 6, count), p.token());
  } else if (key == "TEXTURE_COORDINATES") {
    p.token();
    const std::size_t dim = p.count();
    p.numbers(p.times(dim, count), p.token());
  } else if (key == "COLOR_SCALARS") {
    p.token();
    const std::size_t n = p.count();
    p.numbers(p.times(n, count), p.binary ? "unsigned_char" : "float");
  } else if (key == "LOOKUP_TABLE") {
    p.token();
    const std::size_t n = p.count();
    p.numbers(p.times(4, n), p.binary ? "unsigned_char" : "float");
  } else if (key == "FIELD") {
    p.token();
    const std::size_t arrays = p.count();
    for (std::size_t a = 0; a < arrays; ++a) {
      const std::string name = p.token();
      const std::size_t components = p.count(), tuples = p.count();
      const std::string type = p.token();
      const std::vector<double> values = p.numbers(p.times(components, tuples), type);
      if (components == 0) continue;
      if (point_data && data.value_name.empty() && wanted && name == wanted && tuples == count) {
        data.values.resize(count);
        for (std::size_t i = 0; i < count; ++i) data.values[i] = values[i * std::size_t(components)];
        data.value_name = name;
      }
    }
  } else {
    p.fail("unsupported attribute '" + key + "'");
  }
}

Dataset parse(Parser& p, const char* wanted) {
  const std::string header = p.line();
  if (header.rfind("# vtk DataFile Version", 0) != 0)
    p.fail("not a legacy VTK file (no '# vtk DataFile Version')");
  if (std::sscanf(header.c_str() + 22, "%d.%d", &p.version_major, &p.version_minor) != 2)
    p.fail("unreadable version in '" + header + "'");
  if (p.version_major > 5 || (p.version_major == 5 && p.version_minor > 1))
    p.fail("file version " + std::to_string(p.version_major) + "." + std::to_string(p.version_minor) +
           " is newer than 5.1");
  p.line();  // title
  const std::string format = p.token();
  if (format == "BINARY")
    p.binary = true;
  else if (format != "ASCII")
    p.fail("expected ASCII or BINARY, got '" + format + "'");
  if (p.token() != "DATASET") p.fail("expected DATASET");
  const std::string kind = p.token();
  if (kind != "STRUCTURED_GRID" && kind != "UNSTRUCTURED_GRID" && kind != "POLYDATA")
    p.fail("DATASET " + kind + " is not supported (STRUCTURED_GRID, UNSTRUCTURED_GRID, POLYDATA)");
  Dataset data;
  std::vector<long long> offsets, connectivity, types;
  std::size_t attribute_count = 0;
  bool point_data = false, have_points = false;
  while (!p.at_end()) {
    const std::string key = p.token();
    if (key == "DIMENSIONS") {
      for (auto& d : data.dims) {
        const long long v = p.integer();
        if (v < 1 || v > (1 << 24)) p.fail("DIMENSIONS out of range");
        d = std::size_t(v);
      }
    } else if (key == "POINTS") {
      const std::size_t n = p.count();
      data.points = p.numbers(p.times(3, n), p.token());
      have_points = true;
    } else if (key == "CELLS") {
      read_cells(p, offsets, connectivity);
    } else if (key == "CELL_TYPES") {
      types = p.integers(p.count(), "int");
    } else if (key == "VERTICES" || key == "LINES" || key == "POLYGONS" || key == "TRIANGLE_STRIPS") {
      std::vector<long long> o, c;
      read_cells(p, o, c);
    } else if (key == "POINT_DATA" || key == "CELL_DATA") {
      point_data = key == "POINT_DATA";
      attribute_count = p.count();
    } else if (key == "METADATA") {
      while (!p.at_end() && !p.line().empty()) {
      }
    } else if (attribute_count > 0 || key == "FIELD") {
      read_attribute(p, key, attribute_count, point_data, wanted, data);
    } else {
      p.fail("unexpected keyword '" + key + "'");
    }
  }
  if (!have_points) p.fail("no POINTS");
  if (data.points.empty()) p.fail("POINTS declares no points");
  const std::size_t n = data.points.size() / 3;
  if (kind == "STRUCTURED_GRID" && (unsigned __int128)data.dims[0] * data.dims[1] * data.dims[2] != n)
    p.fail("DIMENSIONS do not match the number of points");
  if (kind != "STRUCTURED_GRID") data.dims[0] = data.dims[1] = data.dims[2] = 0;
  if (kind == "UNSTRUCTURED_GRID" && !offsets.empty()) {
    if (types.size() + 1 != offsets.size()) p.fail("CELL_TYPES count differs from the number of cells");
    for (std::size_t c = 0; c < types.size(); ++c) {
      const long long* ids = connectivity.data() + offsets[c];
      const long long size = offsets[c + 1] - offsets[c];
      for (long long k = 0; k < size; ++k)
        if (ids[k] < 0 || std::size_t(ids[k]) >= n) p.fail("cell point index out of range");
      const std::vector<std::array<int, 4>>* split = nullptr;
      std::size_t expected = 0;
      switch (types[c]) {
        case 10:
          split = &kTetra, expected = 4;
          break;
        case 11:
          split = &kVoxel, expected = 8;
          break;
        case 12:
          split = &kHexahedron, expected = 8;
          break;
        case 13:
          split = &kWedge, expected = 6;
          break;
        case 14:
          split = &kPyramid, expected = 5;
          break;
        default:
          break;  // other cells: points only
      }
      if (!split) continue;
      if (std::size_t(size) != expected)
        p.fail("cell " + std::to_string(c) + " of type " + std::to_string(types[c]) + " has " +
               std::to_string(size) + " points");
      for (const auto& tet : *split)
        for (int v : tet) data.tets.push_back(ids[v]);
    }
  }
  if (wanted && data.value_name.empty())
    throw Failure{EGK_ERROR_INVALID_ARGUMENT, "no point scalars named '" + std::string(wanted) + "'"};
  if (!data.values.empty() && data.values.size() != n)
    p.fail("POINT_DATA count differs from the point count");
  return data;
}

egk_status read_vtk(egk_context context, const char* path, const egk_read_options* options) {
  std::vector<unsigned char> bytes;
  egk_status status = egk_plugins::read_file_bytes(path, bytes);
  if (status != EGK_OK) return status;
  Dataset data;
  try {
    Parser parser(bytes, path);
    data = parse(parser, options ? options->variable : nullptr);
  } catch (const Failure& failure) {
    return egk_plugin_error(failure.status, "%s", failure.message.c_str());
  } catch (const std::exception& error) {
    return egk_plugin_error(EGK_ERROR_FORMAT, "%s: %s", path, error.what());
  }
  const std::size_t n = data.points.size() / 3;
  status = egk_context_set_points(context, data.points.data(), data.points.data() + 1, data.points.data() + 2,
                                  n, 3 * sizeof(double), EGK_ARRAY_COPY);
  if (status == EGK_OK && !data.values.empty())
    status = egk_context_set_values(context, data.values.data(), n, sizeof(double), EGK_ARRAY_COPY);
  if (status == EGK_OK && data.dims[0] >= 2 && data.dims[1] >= 2 && data.dims[2] >= 2)
    status = egk_context_set_structured(context, data.dims[0], data.dims[1], data.dims[2]);
  if (status == EGK_OK && !data.tets.empty()) {
    std::vector<int64_t> tets(data.tets.begin(), data.tets.end());
    status = egk_context_set_tetrahedra(context, tets.data(), tets.size() / 4, EGK_ARRAY_COPY);
  }
  return status;
}

const egk_reader_desc kReaders[] = {
    {"vtk", "vtk",
     "legacy VTK (ASCII/BINARY, <= 5.1): structured/unstructured grids, polydata, point scalars", read_vtk}};
const egk_plugin_desc kPlugin = {EGK_PLUGIN_ABI_VERSION, "vtk_reader", 1, kReaders, 0, nullptr};

}  // namespace

extern "C" EGK_PLUGIN_EXPORT const egk_plugin_desc* egk_plugin_entry(void) {
  return &kPlugin;
}
