// Reader plugin: legacy VTK files (ASCII or BINARY big-endian, file versions up to 5.1):
// STRUCTURED_GRID (dimensions -> the cells topology), UNSTRUCTURED_GRID (volume cells split into
// tetrahedra by their corners, read_cells.hpp: linear, quadratic and Lagrange tetrahedra, hexahedra,
// wedges, pyramids; higher-order nodes and other cells contribute their points only), POLYDATA (points).
// POINT_DATA SCALARS give the values: options->variable names one, else the first; a CELL_DATA field
// (named, or the first cell SCALARS of a file without point scalars) becomes point values by
// options->cell_data (average or centers). Anything else is a clear FORMAT error.
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "egk/egk_plugin.h"
#include "read_cells.hpp"
#include "read_common.hpp"

namespace {

using egk_read::printable;

struct Failure {
  egk_status status;
  std::string message;
};

std::string number_text(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.17g", value);
  return text;
}

// Reads the tokens and data of a legacy VTK file. Nothing is allocated for what the file merely
// declares: values are read one by one (ASCII) or after checking that all of them are present (BINARY),
// and every declared count is at most the file's size (each item takes at least a byte).
class Parser {
 public:
  Parser(const std::vector<unsigned char>& bytes, const char* path) : bytes_(bytes), path_(path) {}
  bool binary = false;
  int version_major = 0, version_minor = 0;

  const std::string& path() const { return path_; }
  [[noreturn]] void fail(const std::string& what) const {
    throw Failure{EGK_ERROR_FORMAT, path_ + ": line " + std::to_string(line_) + ": " + what};
  }
  bool at_end() {
    skip_space();
    return pos_ >= bytes_.size();
  }
  // The rest of the current line (without the newline).
  std::string line() {
    const std::size_t begin = pos_;
    while (pos_ < bytes_.size() && bytes_[pos_] != '\n') ++pos_;
    std::string text(bytes_.begin() + begin, bytes_.begin() + pos_);
    if (pos_ < bytes_.size()) ++pos_, ++line_;
    if (!text.empty() && text.back() == '\r') text.pop_back();
    return text;
  }
  std::string token() {
    skip_space();
    const std::size_t begin = pos_;
    while (pos_ < bytes_.size() && !std::isspace(bytes_[pos_])) ++pos_;
    if (pos_ == begin) fail("unexpected end of file");
    return std::string(bytes_.begin() + begin, bytes_.begin() + pos_);
  }
  // A whole decimal integer within the 64-bit range: "1e3", "0x10", "12abc" and "1\0" are refused.
  long long integer() { return integer_of(token()); }
  long long integer_of(const std::string& t) const {
    char* end = nullptr;
    errno = 0;
    const long long value = std::strtoll(t.c_str(), &end, 10);
    if (end == t.c_str() || end != t.c_str() + t.size()) fail("'" + printable(t) + "' is not an integer");
    if (errno == ERANGE) fail("'" + printable(t) + "' is beyond the 64-bit integer range");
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
  // a * b items, refused if more than the file could hold (so no product of counts overflows).
  std::size_t times(std::size_t a, std::size_t b) const {
    if (a != 0 && b > bytes_.size() / a)
      fail("declares " + std::to_string(a) + " x " + std::to_string(b) + " values, more than the file holds");
    return a * b;
  }
  void end_of_line() {  // after a keyword line's last token, before binary data
    while (pos_ < bytes_.size() && bytes_[pos_] != '\n') {
      if (!std::isspace(bytes_[pos_])) fail("unexpected text after the keyword's arguments");
      ++pos_;
    }
    if (pos_ < bytes_.size()) ++pos_, ++line_;
  }

  // n numbers of a VTK data type follow; read them with next_number() or next_index(). BINARY data is
  // checked to be all present here, ASCII numbers as they are read.
  void begin_numbers(std::size_t n, const std::string& type) {
    type_ = type;
    type_size_ = type_size(type);
    type_kind_ = type == "float"                                                            ? Kind::kFloat
                 : type == "double"                                                         ? Kind::kDouble
                 : type.rfind("unsigned", 0) == 0 || type.find("uint") != std::string::npos ? Kind::kUnsigned
                                                                                            : Kind::kSigned;
    numbers_left_ = n;
    numbers_total_ = n;
    if (!binary) return;
    end_of_line();
    if (n > (bytes_.size() - pos_) / type_size_)
      fail("binary data of " + std::to_string(n) + " " + printable(type) + " runs past the end (" +
           std::to_string(n) + " x " + std::to_string(type_size_) + " bytes declared, " +
           std::to_string(bytes_.size() - pos_) + " left)");
  }
  double next_number() {
    if (numbers_left_ == 0) fail("internal: more numbers read than declared");
    --numbers_left_;
    if (binary) {
      const double value = load(bytes_.data() + pos_);
      pos_ += type_size_;
      return value;
    }
    if (at_end())
      fail("the file ends after " + std::to_string(numbers_total_ - numbers_left_ - 1) + " of the " +
           std::to_string(numbers_total_) + " " + printable(type_) + " values declared");
    const std::string t = token();
    char* end = nullptr;
    const double value = std::strtod(t.c_str(), &end);
    if (end == t.c_str() || end != t.c_str() + t.size()) fail("'" + printable(t) + "' is not a number");
    return value;
  }
  // An index or a count within the numbers: a whole number within +-2^53 (exact as a double).
  long long next_index() {
    const double v = next_number();
    if (!(std::abs(v) <= 9007199254740992.0) || v != std::floor(v))
      fail("'" + number_text(v) + "' is not an index");
    return (long long)v;
  }
  // Skips the numbers not read yet (BINARY: without loading them).
  void skip_rest() {
    if (binary) {
      pos_ += numbers_left_ * type_size_;
      numbers_left_ = 0;
    }
    while (numbers_left_ > 0) next_number();
  }
  void skip_numbers(std::size_t n, const std::string& type) {
    begin_numbers(n, type);
    skip_rest();
  }
  std::vector<double> numbers(std::size_t n, const std::string& type) {
    begin_numbers(n, type);
    std::vector<double> out;
    if (binary) out.reserve(n);  // present: checked by begin_numbers
    while (numbers_left_ > 0) out.push_back(next_number());
    return out;
  }
  std::vector<long long> indices(std::size_t n, const std::string& type) {
    begin_numbers(n, type);
    std::vector<long long> out;
    if (binary) out.reserve(n);
    while (numbers_left_ > 0) out.push_back(next_index());
    return out;
  }
  std::size_t numbers_left() const { return numbers_left_; }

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
    if (t == "short" || t == "unsigned_short" || t == "vtktypeint16" || t == "vtktypeuint16") return 2;
    if (t == "char" || t == "unsigned_char" || t == "bit" || t == "vtktypeint8" || t == "vtktypeuint8")
      return 1;
    fail("unknown data type '" + printable(t) + "'");
  }
  double load(const unsigned char* p) const {
    std::uint64_t raw = 0;
    for (std::size_t k = 0; k < type_size_; ++k) raw = raw << 8 | p[k];  // big endian
    if (type_kind_ == Kind::kFloat) {
      const std::uint32_t bits = std::uint32_t(raw);
      float f;
      std::memcpy(&f, &bits, 4);
      return f;
    }
    if (type_kind_ == Kind::kDouble) {
      double d;
      std::memcpy(&d, &raw, 8);
      return d;
    }
    if (type_kind_ == Kind::kUnsigned) return double(raw);
    if (type_size_ < 8 && (raw >> (8 * type_size_ - 1)) & 1) raw |= ~std::uint64_t(0) << (8 * type_size_);
    return double(std::int64_t(raw));
  }
  enum class Kind { kFloat, kDouble, kSigned, kUnsigned };
  const std::vector<unsigned char>& bytes_;
  std::string path_;
  std::size_t pos_ = 0;
  std::size_t line_ = 1;
  std::string type_;
  Kind type_kind_ = Kind::kFloat;
  std::size_t type_size_ = 1, numbers_left_ = 0, numbers_total_ = 0;
};

struct Dataset {
  std::vector<double> points;  // xyz interleaved
  std::size_t dims[3] = {0, 0, 0};
  std::vector<int64_t> tets;
  std::vector<double> values;  // the point field chosen
  std::string value_name;
  std::vector<double> cell_values;  // the cell field chosen
  std::string cell_value_name;
};

// Legacy cells: `size` ints, per cell its point count and then its points.
void read_cell_lists(Parser& p, std::size_t cells, std::size_t size, std::vector<long long>& offsets,
                     std::vector<long long>& connectivity) {
  p.begin_numbers(size, "int");
  offsets.push_back(0);
  for (std::size_t c = 0; c < cells; ++c) {
    if (p.numbers_left() == 0)
      p.fail("CELLS list shorter than declared: it ends before cell " + std::to_string(c) + " of " +
             std::to_string(cells));
    const long long k = p.next_index();
    if (k < 0 || std::uint64_t(k) > p.numbers_left())
      p.fail("CELLS list shorter than declared: cell " + std::to_string(c) + " declares " +
             std::to_string(k) + " points, " + std::to_string(p.numbers_left()) + " entries remain");
    for (long long j = 0; j < k; ++j) connectivity.push_back(p.next_index());
    offsets.push_back((long long)connectivity.size());
  }
  p.skip_rest();  // entries past the declared cells
}

// The offsets must start at 0, never decrease and end at the connectivity's size: then every cell's
// range [offsets[c], offsets[c + 1]) lies within the connectivity.
void check_offsets(Parser& p, const std::vector<long long>& offsets, std::size_t connectivity_size) {
  const std::string rule = "OFFSETS must start at 0 and end at the CONNECTIVITY size: ";
  if (offsets.empty()) p.fail(rule + "OFFSETS is empty");
  if (offsets.front() != 0) p.fail(rule + "cell 0 starts at offset " + std::to_string(offsets.front()));
  for (std::size_t c = 1; c < offsets.size(); ++c)
    if (offsets[c] < offsets[c - 1])
      p.fail("OFFSETS decrease at cell " + std::to_string(c - 1) + ": it starts at offset " +
             std::to_string(offsets[c - 1]) + " and ends at " + std::to_string(offsets[c]));
  if (std::uint64_t(offsets.back()) == connectivity_size) return;
  if (offsets.size() == 1)
    p.fail(rule + "no cells, but the CONNECTIVITY has " + std::to_string(connectivity_size) + " entries");
  p.fail(rule + "the last cell, cell " + std::to_string(offsets.size() - 2) + ", ends at offset " +
         std::to_string(offsets.back()) + ", the CONNECTIVITY has " + std::to_string(connectivity_size) +
         " entries");
}

// 5.x cells: OFFSETS (cells + 1 entries) and CONNECTIVITY arrays.
void read_offsets_and_connectivity(Parser& p, std::size_t offset_count, std::size_t connectivity_count,
                                   std::vector<long long>& offsets, std::vector<long long>& connectivity) {
  std::string key = p.token();
  if (key != "OFFSETS") p.fail("expected OFFSETS, got '" + printable(key) + "'");
  offsets = p.indices(offset_count, p.token());
  key = p.token();
  if (key != "CONNECTIVITY") p.fail("expected CONNECTIVITY, got '" + printable(key) + "'");
  connectivity = p.indices(connectivity_count, p.token());
  check_offsets(p, offsets, connectivity.size());
}

// Cells: legacy "KEY n size" + size ints, or (>= 5.0) "KEY n_offsets n_connectivity" + OFFSETS +
// CONNECTIVITY. Leaves offsets (cells + 1 entries, checked) and connectivity.
void read_cells(Parser& p, std::vector<long long>& offsets, std::vector<long long>& connectivity) {
  const std::size_t first = p.count(), second = p.count();
  offsets.clear(), connectivity.clear();
  if (p.version_major >= 5)
    read_offsets_and_connectivity(p, first, second, offsets, connectivity);
  else
    read_cell_lists(p, first, second, offsets, connectivity);
}

// count tuples of `components` numbers: keeps the first component of each as the values if `take`.
void read_tuples(Parser& p, std::size_t count, std::size_t components, const std::string& type, bool take,
                 bool point_data, const std::string& name, Dataset& data) {
  p.begin_numbers(p.times(count, components), type);
  if (!take || components == 0) return p.skip_rest();
  std::vector<double> values;
  if (p.binary) values.reserve(count);  // present: checked by begin_numbers
  for (std::size_t i = 0; i < count; ++i) {
    values.push_back(p.next_number());
    for (std::size_t c = 1; c < components; ++c) p.next_number();
  }
  (point_data ? data.values : data.cell_values) = std::move(values);
  (point_data ? data.value_name : data.cell_value_name) = name;
}

void read_scalars(Parser& p, std::size_t count, bool point_data, const char* wanted, Dataset& data) {
  const std::string name = p.token(), type = p.token();
  // optional component count, then LOOKUP_TABLE
  std::string next = p.token();
  long long components = 1;
  if (next != "LOOKUP_TABLE") {
    components = p.integer_of(next);
    if (components < 1 || components > 4) p.fail("SCALARS component count must be 1 to 4");
    next = p.token();
  }
  if (next != "LOOKUP_TABLE") p.fail("expected LOOKUP_TABLE after SCALARS " + printable(name));
  p.token();  // table name
  const std::string& chosen = point_data ? data.value_name : data.cell_value_name;
  const bool take = chosen.empty() && (!wanted || name == wanted);
  read_tuples(p, count, std::size_t(components), type, take, point_data, name, data);
}

void read_field(Parser& p, std::size_t count, bool point_data, const char* wanted, Dataset& data) {
  p.token();
  const std::size_t arrays = p.count();
  for (std::size_t a = 0; a < arrays; ++a) {
    const std::string name = p.token();
    const std::size_t components = p.count(), tuples = p.count();
    const std::string type = p.token();
    const std::string& chosen = point_data ? data.value_name : data.cell_value_name;
    const bool take = chosen.empty() && wanted && name == wanted && tuples == count;
    read_tuples(p, tuples, components, type, take, point_data, name, data);
  }
}

// One attribute of POINT_DATA / CELL_DATA with `count` tuples; keeps the chosen point and cell scalars.
void read_attribute(Parser& p, const std::string& key, std::size_t count, bool point_data, const char* wanted,
                    Dataset& data) {
  if (key == "SCALARS") {
    read_scalars(p, count, point_data, wanted, data);
  } else if (key == "VECTORS" || key == "NORMALS") {
    p.token();
    p.skip_numbers(p.times(3, count), p.token());
  } else if (key == "TENSORS" || key == "TENSORS6") {
    p.token();
    p.skip_numbers(p.times(key == "TENSORS" ? 9 : 6, count), p.token());
  } else if (key == "TEXTURE_COORDINATES") {
    p.token();
    const std::size_t dim = p.count();
    p.skip_numbers(p.times(dim, count), p.token());
  } else if (key == "COLOR_SCALARS") {
    p.token();
    const std::size_t n = p.count();
    p.skip_numbers(p.times(n, count), p.binary ? "unsigned_char" : "float");
  } else if (key == "LOOKUP_TABLE") {
    p.token();
    const std::size_t n = p.count();
    p.skip_numbers(p.times(4, n), p.binary ? "unsigned_char" : "float");
  } else if (key == "FIELD") {
    read_field(p, count, point_data, wanted, data);
  } else {
    p.fail("unsupported attribute '" + printable(key) + "'");
  }
}

// "# vtk DataFile Version M.m": M and m of one or two digits.
void read_version(Parser& p, const std::string& header) {
  const char* text = header.c_str() + 22;  // after the prefix, checked by the caller
  while (*text == ' ') ++text;
  int numbers[2] = {0, 0};
  for (int k = 0; k < 2; ++k) {
    int digits = 0;
    for (; std::isdigit(static_cast<unsigned char>(*text)) && digits < 3; ++text, ++digits)
      numbers[k] = 10 * numbers[k] + (*text - '0');
    if (digits == 0 || digits > 2 || (k == 0 && *text++ != '.'))
      p.fail("unreadable version in '" + printable(header) + "'");
  }
  p.version_major = numbers[0], p.version_minor = numbers[1];
  if (p.version_major > 5 || (p.version_major == 5 && p.version_minor > 1))
    p.fail("file version " + std::to_string(p.version_major) + "." + std::to_string(p.version_minor) +
           " is newer than 5.1");
}

// A volume cell type (read_cells.hpp's VTK table): its shape, and the nodes it needs. Linear cells that
// list more nodes than their corners are read as VTK reads them, by their corners (a FEM writer's 20-node
// hexahedron as type 12); quadratic cells need exactly their nodes, Lagrange cells at least their corners
// (the count depends on the order): nodes 0 means at least the corners. Higher-order cells list their
// corners first: they are split by those, every node staying a point. False: not a volume cell (its
// points only).
using VolumeCell = egk_cells::VtkCell;

bool volume_cell(long long type, VolumeCell& cell) {
  return egk_cells::vtk_volume_cell(type, cell);
}

// Checks every cell's point indices, type and size, naming the cell; returns the number of tetrahedra.
std::size_t check_cells(Parser& p, const std::vector<long long>& offsets,
                        const std::vector<long long>& connectivity, const std::vector<long long>& types,
                        std::size_t n) {
  if (types.size() + 1 != offsets.size())
    p.fail("CELL_TYPES has " + std::to_string(types.size()) + " entries for " +
           std::to_string(offsets.size() - 1) + " cells");
  std::size_t tets = 0;
  for (std::size_t c = 0; c < types.size(); ++c) {
    const long long* ids = connectivity.data() + offsets[c];
    const long long size = offsets[c + 1] - offsets[c];
    for (long long k = 0; k < size; ++k)
      if (ids[k] < 0 || std::uint64_t(ids[k]) >= n)
        p.fail("cell " + std::to_string(c) + " has point index " + std::to_string(ids[k]) + " outside [0, " +
               std::to_string(n) + ")");
    if (types[c] < 0 || types[c] > 255)
      p.fail("cell " + std::to_string(c) + " has cell type " + std::to_string(types[c]) +
             " outside [0, 255]");
    VolumeCell cell;
    if (!volume_cell(types[c], cell)) continue;
    const std::size_t corners = egk_cells::corner_count(cell.shape);
    if (cell.nodes != 0 && std::size_t(size) != cell.nodes)
      p.fail("cell " + std::to_string(c) + " of type " + std::to_string(types[c]) + " has " +
             std::to_string(size) + " points, not " + std::to_string(cell.nodes));
    if (std::size_t(size) < corners)
      p.fail("cell " + std::to_string(c) + " of type " + std::to_string(types[c]) + " has " +
             std::to_string(size) + " points, fewer than its " + std::to_string(corners) + " corners");
    tets += egk_cells::split_of(cell.shape).size();
  }
  return tets;
}

// The unstructured grid's cells as tetrahedra, stored once at their exact size (checked cells only).
// With `cells`, also every cell for a cell field: all the nodes it lists (each node belongs to the cells
// that list it, as in VTK), or its corners only (`corners_only`, for cell centres).
void split_cells(Parser& p, const std::vector<long long>& offsets, const std::vector<long long>& connectivity,
                 const std::vector<long long>& types, std::size_t n, Dataset& data,
                 egk_cells::CellList* cells, bool corners_only) {
  data.tets.reserve(4 * check_cells(p, offsets, connectivity, types, n));
  std::vector<int64_t> nodes;
  for (std::size_t c = 0; c < types.size(); ++c) {
    nodes.assign(connectivity.begin() + offsets[c], connectivity.begin() + offsets[c + 1]);
    VolumeCell cell;
    const bool volume = volume_cell(types[c], cell);
    if (volume) egk_cells::append_tetrahedra(cell.shape, nodes.data(), data.tets);
    if (!cells) continue;
    const std::size_t listed = volume && corners_only ? egk_cells::corner_count(cell.shape) : nodes.size();
    cells->add(nodes.data(), listed, data.tets.size());
  }
}

// A cell field of a STRUCTURED_GRID's cells (VTK's cell order: i fastest), with the tetrahedra of the
// structured split for the cells' volumes.
void structured_cells(const std::size_t dims[3], egk_cells::CellList& cells, std::vector<int64_t>& tets) {
  egk_cells::append_structured_block(dims[0], dims[1], dims[2], 0, tets);
  const std::size_t nx = dims[0], ny = dims[1];
  for (std::size_t k = 0; k + 1 < dims[2]; ++k)
    for (std::size_t j = 0; j + 1 < ny; ++j)
      for (std::size_t i = 0; i + 1 < nx; ++i) {
        int64_t corners[8];
        for (int c = 0; c < 8; ++c)
          corners[c] = int64_t((i + (c & 1)) + nx * ((j + ((c >> 1) & 1)) + ny * (k + ((c >> 2) & 1))));
        cells.add(corners, 8, 4 * 5 * (cells.size() + 1));
      }
}

// The cell field as the dataset's field: averaged to the points (points in no cell dropped), or one point
// per cell centre (no cells, no dims).
void apply_cell_field(Parser& p, egk_cells::CellList& cells, std::vector<int64_t>& cell_tets, bool centers,
                      Dataset& data) {
  if (data.cell_values.size() != cells.size())  // the count of the CELL_DATA that gave the field
    p.fail("CELL_DATA declares " + std::to_string(data.cell_values.size()) + " cells, the file has " +
           std::to_string(cells.size()));
  if (centers) {
    for (std::size_t c = 0; c < cells.size(); ++c)
      if (cells.offsets[c + 1] == cells.offsets[c])
        p.fail("cell " + std::to_string(c) + " lists no points, so it has no centre");
    std::vector<double> points;
    egk_cells::cell_centers(data.points.data(), cells, points);
    data.points = std::move(points);
    data.values = std::move(data.cell_values);
    data.tets.clear();
    data.dims[0] = data.dims[1] = data.dims[2] = 0;
    return;
  }
  egk_cells::drop_points_in_no_cell(data.points, cells, cell_tets);
  if (data.points.empty()) p.fail("no point belongs to a cell, so the cell field gives no point a value");
  data.values = egk_cells::average_to_points(data.points.size() / 3, data.points.data(), cells, cell_tets,
                                             data.cell_values);
}

Dataset parse(Parser& p, const char* wanted, bool centers) {
  const std::string header = p.line();
  if (header.rfind("# vtk DataFile Version", 0) != 0)
    p.fail("not a legacy VTK file (no '# vtk DataFile Version')");
  read_version(p, header);
  p.line();  // title
  const std::string format = p.token();
  if (format == "BINARY")
    p.binary = true;
  else if (format != "ASCII")
    p.fail("expected ASCII or BINARY, got '" + printable(format) + "'");
  if (p.token() != "DATASET") p.fail("expected DATASET");
  const std::string kind = p.token();
  if (kind != "STRUCTURED_GRID" && kind != "UNSTRUCTURED_GRID" && kind != "POLYDATA")
    p.fail("DATASET " + printable(kind) + " is not supported (STRUCTURED_GRID, UNSTRUCTURED_GRID, POLYDATA)");
  Dataset data;
  std::vector<long long> offsets, connectivity, types;
  std::size_t attribute_count = 0;
  bool point_data = false, have_points = false;
  while (!p.at_end()) {
    const std::string key = p.token();
    if (key == "DIMENSIONS") {
      for (auto& d : data.dims) {
        const long long v = p.integer();
        if (v < 1 || v > (1 << 24)) p.fail("DIMENSIONS " + std::to_string(v) + " outside [1, 2^24]");
        d = std::size_t(v);
      }
    } else if (key == "POINTS") {
      const std::size_t n = p.count();
      data.points = p.numbers(p.times(3, n), p.token());
      have_points = true;
    } else if (key == "CELLS") {
      read_cells(p, offsets, connectivity);
    } else if (key == "CELL_TYPES") {
      types = p.indices(p.count(), "int");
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
      p.fail("unexpected keyword '" + printable(key) + "'");
    }
  }
  if (!have_points) p.fail("no POINTS");
  if (data.points.empty()) p.fail("POINTS declares no points");
  const std::size_t n = data.points.size() / 3;
  if (kind == "STRUCTURED_GRID" && (unsigned __int128)data.dims[0] * data.dims[1] * data.dims[2] != n)
    p.fail("DIMENSIONS do not match the number of points");
  if (kind != "STRUCTURED_GRID") data.dims[0] = data.dims[1] = data.dims[2] = 0;
  if (wanted && data.value_name.empty() && data.cell_value_name.empty())
    throw Failure{EGK_ERROR_INVALID_ARGUMENT, "no point or cell scalars named '" + std::string(wanted) + "'"};
  // A point field wins; a cell field is read if named, or if the file has no point scalars.
  const bool cell_field = data.value_name.empty() && !data.cell_value_name.empty();
  if (centers && !cell_field)
    throw Failure{EGK_ERROR_INVALID_ARGUMENT,
                  data.value_name.empty()
                      ? p.path() + ": the file has no cell field: cell_data centers does not apply"
                      : p.path() + ": its field '" + printable(data.value_name) +
                            "' is given at the points, not on cells: cell_data centers does not apply"};
  egk_cells::CellList cells;
  if (kind == "UNSTRUCTURED_GRID" && !offsets.empty())
    split_cells(p, offsets, connectivity, types, n, data, cell_field ? &cells : nullptr, centers);
  if (!data.values.empty() && data.values.size() != n)
    p.fail("POINT_DATA count differs from the point count");
  if (!cell_field) return data;
  std::vector<int64_t> structured_tets;
  if (kind == "POLYDATA")
    p.fail("a POLYDATA cell field is not read (only UNSTRUCTURED_GRID and STRUCTURED_GRID)");
  if (kind == "STRUCTURED_GRID") {
    if (data.dims[0] < 2 || data.dims[1] < 2 || data.dims[2] < 2)
      p.fail("a cell field of a STRUCTURED_GRID with a dimension of 1 (cells without volume) is not read");
    structured_cells(data.dims, cells, structured_tets);
  }
  apply_cell_field(p, cells, kind == "STRUCTURED_GRID" ? structured_tets : data.tets, centers, data);
  return data;
}

// Memory: no container is sized from a declared count before its data is known to be present (ASCII
// values are appended as they are read, BINARY ones after checking that they are all there), and every
// stored number comes from at least 2 bytes (ASCII) or 1 byte (BINARY) of the file; the file's bytes are
// freed before the context copies the result. Points and values, held twice while the context copies
// them: peak under 3x the file size for ASCII, 4x for BINARY float (16x for BINARY char points). Cells are
// the worst case: the 5 tetrahedra of a hexahedron take 160 bytes for its 21 or more ASCII bytes, stored
// once at their exact size and held twice while the context copies them: under 18x the file (measured:
// 17.6x for a million ASCII hexahedra, 9x for BINARY ones). A cell field adds a copy of its cells' node
// lists (8 bytes a node and 16 a cell, each node taking at least 2 ASCII or 4 BINARY bytes) and a double
// per cell and per point.
egk_status read_vtk_file(egk_context context, const char* path, const egk_read_options* options) {
  if (const egk_status refused = egk_read::refuse_steps(path, options, "legacy VTK")) return refused;
  Dataset data;
  {
    std::vector<unsigned char> bytes;
    const egk_status status = egk_read::read_file_bytes(path, bytes);
    if (status != EGK_OK) return status;
    try {
      Parser parser(bytes, path);
      data = parse(parser, options ? options->variable : nullptr,
                   options && options->cell_data == EGK_CELL_DATA_CENTERS);
    } catch (const Failure& failure) {
      return egk_plugin_error(failure.status, "%s", failure.message.c_str());
    }
  }  // the file's bytes are freed here
  return egk_read::fill_context(context, data.points.data(), data.points.data() + 1, data.points.data() + 2,
                                data.points.size() / 3, 3 * sizeof(double), data.values, data.dims,
                                data.tets);
}

egk_status read_vtk(egk_context context, const char* path, const egk_read_options* options) {
  return egk_read::guarded_read(read_vtk_file, context, path, options);
}

const egk_reader_desc kReaders[] = {
    {"vtk", "vtk",
     "legacy VTK (ASCII/BINARY, <= 5.1): structured/unstructured grids, polydata, point scalars", read_vtk}};

}  // namespace

EGK_READER_PLUGIN(reader_plugin, "vtk_reader", kReaders)
