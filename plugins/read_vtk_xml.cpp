// Reader plugin: VTK XML files (.vtu, .vts, .vtr, .vti) and the parallel .pvtu and .pvts that name piece
// files. DataArrays ascii, binary (inline base64) or appended (raw or base64); header_type UInt32 or
// UInt64; compressors zlib, LZ4 and LZMA; either byte order. The XML is parsed by expat
// (plugins/vtk_xml_tree.hpp), the data decoded by plugins/vtk_xml_data.hpp.
//
// - Structured kinds with one piece give their dimensions (egk_context_set_structured), so they mesh exactly
//   as a PLOT3D grid; .vtr points come from the coordinates, .vti points from Origin + Direction ·
//   (index × Spacing), index the extent's.
// - Unstructured cells split by plugins/read_cells.hpp (higher-order cells by their corners, every node kept
//   as a point); other cells give their points only.
// - Several pieces (of one file, or the piece files of a .pvtu/.pvts) are joined: points with the same
//   coordinates bit for bit are kept once, structured pieces become tetrahedra.
// - Values: a point array (options->variable: a name or 0-based index; default the active Scalars, else the
//   first), else a cell array (by name, or when the file has no point arrays), averaged to the points or
//   one point per cell (options->cell_data).
#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "egk/egk.h"
#include "egk/egk_plugin.h"
#include "read_cells.hpp"
#include "read_common.hpp"
#include "vtk_xml_data.hpp"
#include "vtk_xml_tree.hpp"

namespace {

using egk_read::printable;
using namespace egk_vtk_xml;

// What a read throws: the status and the whole message (empty: already recorded with egk_plugin_error).
struct Failure {
  egk_status status;
  std::string message;
};

// One VTK XML file: its bytes (which the tree's appended data points into), tree and data layout.
struct File {
  std::string path;
  std::vector<unsigned char> bytes;
  Tree tree;
  Encoding encoding;
  std::string type;                  // the VTKFile type attribute
  const Element* dataset = nullptr;  // the element named by type

  [[noreturn]] void fail(const std::string& what, egk_status status = EGK_ERROR_FORMAT) const {
    throw Failure{status, path + ": " + what};
  }
};

std::string quoted(const std::string& text) {
  return "'" + printable(text) + "'";
}

const std::string& required_attribute(const File& file, const Element& element, const char* key,
                                      const std::string& where) {
  const std::string* value = element.attribute(key);
  if (!value) file.fail(where + ": the " + element.name + " element has no " + key + " attribute");
  return *value;
}

// A whole decimal integer in [minimum, maximum].
long long integer_of(const File& file, const std::string& text, long long minimum, long long maximum,
                     const std::string& what) {
  std::int64_t value = 0;
  std::string trimmed = text;
  while (!trimmed.empty() && trimmed.back() == ' ') trimmed.pop_back();
  while (!trimmed.empty() && trimmed.front() == ' ') trimmed.erase(trimmed.begin());
  if (!AsciiNumbers::to_integer(trimmed, value) || value < minimum || value > maximum)
    file.fail(what + " " + quoted(text) + " is not an integer in [" + std::to_string(minimum) + ", " +
              std::to_string(maximum) + "]");
  return value;
}

std::size_t count_attribute(const File& file, const Element& element, const char* key,
                            const std::string& where, const std::size_t* default_value = nullptr) {
  const std::string* value = element.attribute(key);
  if (!value && default_value) return *default_value;
  if (!value) required_attribute(file, element, key, where);
  return std::size_t(integer_of(file, *value, 0, (1ll << 62), where + ": " + key));
}

// n numbers of an attribute such as Origin, Spacing or Direction; `fallback` if absent.
std::vector<double> numbers_attribute(const File& file, const Element& element, const char* key,
                                      std::size_t n, std::vector<double> fallback) {
  const std::string* text = element.attribute(key);
  if (!text) return fallback;
  AsciiNumbers numbers(*text);
  std::vector<double> out;
  std::string token;
  while (numbers.next(token)) {
    double value = 0;
    if (out.size() == n || !AsciiNumbers::to_double(token, value) || !std::isfinite(value))
      file.fail(element.name + " " + key + " " + quoted(*text) + " is not " + std::to_string(n) +
                " finite numbers");
    out.push_back(value);
  }
  if (out.size() != n)
    file.fail(element.name + " " + key + " " + quoted(*text) + " is not " + std::to_string(n) + " numbers");
  return out;
}

// ---- the file
// ----------------------------------------------------------------------------------------------

Encoding encoding_of(const File& file) {
  const Element& root = file.tree.root();
  Encoding encoding;
  const std::string* order = root.attribute("byte_order");
  if (order && *order == "BigEndian")
    encoding.big_endian = true;
  else if (order && *order != "LittleEndian")
    file.fail("byte_order " + quoted(*order) + " is neither LittleEndian nor BigEndian");
  const std::string* header = root.attribute("header_type");
  if (header && *header == "UInt64")
    encoding.header_size = 8;
  else if (header && *header != "UInt32")
    file.fail("header_type " + quoted(*header) + " is neither UInt32 nor UInt64");
  const std::string* compressor = root.attribute("compressor");
  if (!compressor || compressor->empty())
    encoding.compressor = Compressor::kNone;
  else if (*compressor == "vtkZLibDataCompressor")
    encoding.compressor = Compressor::kZlib;
  else if (*compressor == "vtkLZ4DataCompressor")
    encoding.compressor = Compressor::kLz4;
  else if (*compressor == "vtkLZMADataCompressor")
    encoding.compressor = Compressor::kLzma;
  else
    file.fail("compressor " + quoted(*compressor) +
              " is not vtkZLibDataCompressor, vtkLZ4DataCompressor or vtkLZMADataCompressor");
  return encoding;
}

// Reads and parses the file at path (nothing but a regular file; message from read_file_bytes).
void load(File& file, const std::string& path) {
  file.path = path;
  const egk_status status = egk_read::read_file_bytes(path.c_str(), file.bytes);
  if (status != EGK_OK) throw Failure{status, ""};
  try {
    file.tree = parse_tree(file.bytes);
  } catch (const std::runtime_error& error) {
    file.fail(error.what());
  }
  const Element& root = file.tree.root();
  if (root.name != "VTKFile") file.fail("the root element is " + quoted(root.name) + ", not VTKFile");
  file.type = required_attribute(file, root, "type", "VTKFile");
  file.encoding = encoding_of(file);
  file.dataset = file.tree.child(root, file.type.c_str());
  if (!file.dataset)
    file.fail("VTKFile of type " + quoted(file.type) + " has no " + quoted(file.type) + " element");
}

// ---- DataArrays
// --------------------------------------------------------------------------------------------

// A DataArray's numbers: ASCII text, or decoded binary bytes in the file's byte order.
struct ArrayInput {
  Scalar scalar = Scalar::kFloat32;
  const std::string* text = nullptr;  // ascii
  Bytes bytes;                        // binary, appended
};

// Removes the whitespace of inline base64 text.
std::string without_space(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text)
    if (c != ' ' && c != '\n' && c != '\r' && c != '\t') out += c;
  return out;
}

ArrayInput open_array(const File& file, const Element& array, const std::string& what) {
  ArrayInput input;
  const std::string& type = required_attribute(file, array, "type", what);
  if (!scalar_of(type, input.scalar)) file.fail(what + ": type " + quoted(type) + " is not a numeric type");
  const std::string* format = array.attribute("format");
  if (!format || *format == "ascii") {
    input.text = &array.text;
    return input;
  }
  try {
    if (*format == "binary") {
      const std::string text = without_space(array.text);
      const Stream stream(reinterpret_cast<const unsigned char*>(text.data()), text.size(), true);
      input.bytes = binary_data(stream, 0, file.encoding);
    } else if (*format == "appended") {
      if (!file.tree.has_appended) file.fail(what + ": format appended, but the file has no AppendedData");
      const std::string& encoding = file.tree.appended_encoding;
      if (encoding != "raw" && encoding != "base64")
        file.fail("AppendedData encoding " + quoted(encoding) + " is neither raw nor base64");
      const std::size_t offset = std::size_t(integer_of(file, required_attribute(file, array, "offset", what),
                                                        0, (1ll << 62), what + ": offset"));
      if (offset >= file.tree.appended_size)
        file.fail(what + ": offset " + std::to_string(offset) + " is past the end of the appended data (" +
                  std::to_string(file.tree.appended_size) + (encoding == "raw" ? " bytes)" : " characters)"));
      const Stream stream(file.tree.appended, file.tree.appended_size, encoding == "base64");
      input.bytes = binary_data(stream, offset, file.encoding);
    } else {
      file.fail(what + ": format " + quoted(*format) + " is not ascii, binary or appended");
    }
  } catch (const std::runtime_error& error) {
    file.fail(what + ": " + error.what());
  }
  return input;
}

// The array holds `count` numbers, or fails naming both counts. (ASCII: checked as read.)
void check_binary_count(const File& file, const ArrayInput& input, std::size_t count, const std::string& what,
                        const std::string& expected) {
  const std::size_t size = scalar_size(input.scalar);
  if (input.bytes.size() % size != 0 || input.bytes.size() / size != count)
    file.fail(what + ": holds " + std::to_string(input.bytes.size()) + " bytes, " + expected + " = " +
              std::to_string(count) + " values of " + std::to_string(size) + " bytes expected");
}

// An ASCII array's numbers cannot outnumber half its characters plus one: a larger declared count is
// refused before anything is reserved for it.
void check_ascii_room(const File& file, const ArrayInput& input, std::size_t count, const std::string& what,
                      const std::string& expected) {
  if (count > input.text->size() / 2 + 1)
    file.fail(what + ": " + expected + " = " + std::to_string(count) + " values expected, the text has " +
              std::to_string(input.text->size()) + " characters");
}

[[noreturn]] void fail_ascii_count(const File& file, std::size_t held, bool more, std::size_t count,
                                   const std::string& what, const std::string& expected) {
  file.fail(what + ": holds " + (more ? "more than " : "") + std::to_string(held) + " values, " + expected +
            " = " + std::to_string(count) + " expected");
}

// tuples × components numbers as doubles: every one (keep_all) or the first component of each tuple.
std::vector<double> read_numbers(const File& file, const Element& array, std::size_t tuples,
                                 std::size_t components, bool keep_all, const std::string& what,
                                 const std::string& tuples_name) {
  const std::string expected =
      tuples_name + " " + std::to_string(tuples) + " x NumberOfComponents " + std::to_string(components);
  std::size_t count = 0;
  try {
    count = checked_product(tuples, components, "the value count");
  } catch (const std::runtime_error& error) {
    file.fail(what + ": " + error.what());
  }
  ArrayInput input = open_array(file, array, what);
  std::vector<double> out;
  if (!input.text) {
    check_binary_count(file, input, count, what, expected);
    const std::size_t size = scalar_size(input.scalar);
    out.reserve(keep_all ? count : tuples);
    for (std::size_t k = 0; k < count; ++k)
      if (keep_all || k % components == 0)
        out.push_back(load_double(input.bytes.data() + k * size, input.scalar, file.encoding.big_endian));
    return out;
  }
  check_ascii_room(file, input, count, what, expected);
  out.reserve(keep_all ? count : tuples);
  AsciiNumbers numbers(*input.text);
  std::string token;
  std::size_t k = 0;
  try {
    for (; numbers.next(token); ++k) {
      if (k == count) fail_ascii_count(file, count, true, count, what, expected);
      double value = 0;
      if (!AsciiNumbers::to_double(token, value))
        file.fail(what + ": value " + std::to_string(k) + " " + quoted(token) + " is not a number");
      if (keep_all || k % components == 0) out.push_back(value);
    }
  } catch (const std::runtime_error& error) {
    file.fail(what + ": " + error.what());
  }
  if (k != count) fail_ascii_count(file, k, false, count, what, expected);
  return out;
}

// count integers (indices, offsets, cell types): integer types only.
std::vector<std::int64_t> read_integers(const File& file, const Element& array, std::size_t count,
                                        const std::string& what, const std::string& expected) {
  ArrayInput input = open_array(file, array, what);
  std::vector<std::int64_t> out;
  if (scalar_is_float(input.scalar))
    file.fail(what + ": type " + quoted(*array.attribute("type")) + " is not an integer type");
  if (!input.text) {
    check_binary_count(file, input, count, what, expected);
    const std::size_t size = scalar_size(input.scalar);
    out.resize(count);
    for (std::size_t k = 0; k < count; ++k)
      if (!load_integer(input.bytes.data() + k * size, input.scalar, file.encoding.big_endian, out[k]))
        file.fail(what + ": value " + std::to_string(k) + " is beyond the 64-bit signed range");
    return out;
  }
  check_ascii_room(file, input, count, what, expected);
  out.reserve(count);
  AsciiNumbers numbers(*input.text);
  std::string token;
  try {
    while (numbers.next(token)) {
      if (out.size() == count) fail_ascii_count(file, count, true, count, what, expected);
      std::int64_t value = 0;
      if (!AsciiNumbers::to_integer(token, value))
        file.fail(what + ": value " + std::to_string(out.size()) + " " + quoted(token) +
                  " is not an integer");
      out.push_back(value);
    }
  } catch (const std::runtime_error& error) {
    file.fail(what + ": " + error.what());
  }
  if (out.size() != count) fail_ascii_count(file, out.size(), false, count, what, expected);
  return out;
}

std::size_t components_of(const File& file, const Element& array, const std::string& what) {
  const std::size_t one = 1;
  const std::size_t components = count_attribute(file, array, "NumberOfComponents", what, &one);
  if (components == 0) file.fail(what + ": NumberOfComponents is 0");
  return components;
}

std::string array_name(const Element& array) {
  const std::string* name = array.attribute("Name");
  return name ? *name : std::string();
}

// ---- which field ----------------------------------------------------------------------------------------

// The arrays of a PointData or CellData element (or PPointData, PCellData) and its active Scalars.
struct ArrayList {
  std::vector<std::string> names;
  std::string active;
};

ArrayList arrays_of(const Tree& tree, const Element* data, const char* array_element) {
  ArrayList list;
  if (!data) return list;
  for (const Element* array : tree.children(*data, array_element)) list.names.push_back(array_name(*array));
  if (const std::string* active = data->attribute("Scalars")) list.active = *active;
  return list;
}

struct FieldChoice {
  bool any = false;
  bool on_cells = false;
  std::string name;
  std::size_t index = 0;  // among the point (or cell) arrays
};

std::string names_text(const std::vector<std::string>& names) {
  if (names.empty()) return "none";
  std::string out;
  for (const std::string& name : names) out += (out.empty() ? "" : ", ") + quoted(name);
  return out;
}

bool find_name(const std::vector<std::string>& names, const std::string& name, std::size_t& index) {
  for (std::size_t k = 0; k < names.size(); ++k)
    if (names[k] == name) return index = k, true;
  return false;
}

// The field the values come from: options->variable by name (point arrays first, then cell arrays) or by
// 0-based index (among the point arrays, or the cell arrays if there are none); by default the active
// point Scalars, the first point array, the active cell Scalars, the first cell array.
FieldChoice choose_field(const File& file, const ArrayList& points, const ArrayList& cells,
                         const char* variable) {
  FieldChoice choice;
  const auto pick = [&](bool on_cells, std::size_t index) {
    choice.any = true, choice.on_cells = on_cells, choice.index = index;
    choice.name = (on_cells ? cells : points).names[index];
    return choice;
  };
  std::size_t index = 0;
  if (variable) {
    if (find_name(points.names, variable, index)) return pick(false, index);
    if (find_name(cells.names, variable, index)) return pick(true, index);
    const std::size_t length = std::strlen(variable);
    const bool digits = length > 0 && length < 10 && std::strspn(variable, "0123456789") == length;
    const ArrayList& list = points.names.empty() ? cells : points;
    if (digits && std::size_t(std::atol(variable)) < list.names.size())
      return pick(&list == &cells, std::size_t(std::atol(variable)));
    file.fail("no point or cell array named or numbered " + quoted(variable) + " (point arrays: " +
                  names_text(points.names) + "; cell arrays: " + names_text(cells.names) + ")",
              EGK_ERROR_INVALID_ARGUMENT);
  }
  if (!points.active.empty() && find_name(points.names, points.active, index)) return pick(false, index);
  if (!points.names.empty()) return pick(false, 0);
  if (!cells.active.empty() && find_name(cells.names, cells.active, index)) return pick(true, index);
  if (!cells.names.empty()) return pick(true, 0);
  return choice;
}

// The chosen array in a piece's PointData or CellData: by name when it has one, else by index.
const Element* chosen_array(const File& file, const Element& piece, const FieldChoice& choice,
                            const std::string& where) {
  const char* group = choice.on_cells ? "CellData" : "PointData";
  const Element* data = file.tree.child(piece, group);
  const std::vector<const Element*> arrays =
      data ? file.tree.children(*data, "DataArray") : std::vector<const Element*>();
  for (const Element* array : arrays)
    if (!choice.name.empty() && array_name(*array) == choice.name) return array;
  if (choice.name.empty() && choice.index < arrays.size()) return arrays[choice.index];
  file.fail(where + ": no " + group + " DataArray " +
            quoted(choice.name.empty() ? std::to_string(choice.index) : choice.name));
}

// ---- pieces ---------------------------------------------------------------------------------------------

// What the pieces give: points (xyz), tetrahedra, the cells (for a cell field) and the chosen values.
struct Mesh {
  std::vector<double> points;
  std::vector<std::int64_t> tets;
  egk_cells::CellList cells;
  std::vector<double> point_values, cell_values;
  std::size_t dims[3] = {0, 0, 0};  // one structured piece: its dimensions
  std::size_t pieces = 0;
  std::vector<std::size_t> piece_first;  // per piece: the index of its first point
  bool structured = false;
  bool tets_for_context = true;  // false: one structured piece, meshed by its dimensions
};

std::size_t point_count(const Mesh& mesh) {
  return mesh.points.size() / 3;
}

// The piece's field values, appended to the mesh's point or cell values.
void read_field(const File& file, const Element& piece, const FieldChoice& choice, std::size_t points,
                std::size_t cells, const std::string& where, Mesh& mesh) {
  if (!choice.any) return;
  const Element* array = chosen_array(file, piece, choice, where);
  const std::string what = where + ": " + (choice.on_cells ? "CellData" : "PointData") + " DataArray " +
                           quoted(array_name(*array));
  const std::vector<double> values =
      read_numbers(file, *array, choice.on_cells ? cells : points, components_of(file, *array, what), false,
                   what, choice.on_cells ? "NumberOfCells" : "NumberOfPoints");
  auto& target = choice.on_cells ? mesh.cell_values : mesh.point_values;
  target.insert(target.end(), values.begin(), values.end());
}

// The first DataArray child of `parent` (Points), named.
const Element& first_array(const File& file, const Element& piece, const char* parent,
                           const std::string& where) {
  const Element* holder = file.tree.child(piece, parent);
  if (!holder) file.fail(where + ": no " + parent + " element");
  const Element* array = file.tree.child(*holder, "DataArray");
  if (!array) file.fail(where + ": " + parent + " has no DataArray");
  return *array;
}

void read_points(const File& file, const Element& piece, std::size_t count, const std::string& where,
                 Mesh& mesh) {
  const Element& array = first_array(file, piece, "Points", where);
  const std::string what = where + ": Points DataArray";
  if (components_of(file, array, what) != 3) file.fail(what + ": NumberOfComponents is not 3");
  const std::vector<double> points = read_numbers(file, array, count, 3, true, what, "NumberOfPoints");
  mesh.points.insert(mesh.points.end(), points.begin(), points.end());
}

// ---- unstructured pieces ----------------------------------------------------------------------------------

// The tetrahedra of VTK cell types (read_cells.hpp's table): the shape its first nodes are the corners of,
// and how many nodes it has: exactly that many, Lagrange cells at least. False: a cell without volume
// tetrahedra (its points only).
bool volume_cell(std::int64_t type, egk_cells::Shape& shape, std::size_t& nodes, bool& at_least) {
  egk_cells::VtkCell cell;
  if (!egk_cells::vtk_volume_cell(type, cell)) return false;
  shape = cell.shape;
  nodes = cell.nodes ? cell.nodes : egk_cells::corner_count(cell.shape);
  at_least = cell.lagrange;
  return true;
}

const Element& cell_array(const File& file, const Element& cells, const char* name,
                          const std::string& where) {
  for (const Element* array : file.tree.children(cells, "DataArray"))
    if (array_name(*array) == name) return *array;
  file.fail(where + ": Cells has no DataArray named " + quoted(name));
}

// Offsets are the cells' ends: non-decreasing, from 0, the last = the connectivity's size.
void check_offsets(const File& file, const std::vector<std::int64_t>& offsets, const std::string& what) {
  std::int64_t previous = 0;
  for (std::size_t c = 0; c < offsets.size(); ++c) {
    if (offsets[c] < previous)
      file.fail(what + ": cell " + std::to_string(c) + " ends at offset " + std::to_string(offsets[c]) +
                " before it starts (" + std::to_string(previous) + ")");
    previous = offsets[c];
  }
}

void read_unstructured_piece(const File& file, const Element& piece, const FieldChoice& choice,
                             bool keep_cells, const std::string& where, Mesh& mesh) {
  const std::size_t points = count_attribute(file, piece, "NumberOfPoints", where);
  const std::size_t cells = count_attribute(file, piece, "NumberOfCells", where);
  const std::size_t first = point_count(mesh);
  read_points(file, piece, points, where, mesh);
  if (cells > 0) {
    const Element* holder = file.tree.child(piece, "Cells");
    if (!holder)
      file.fail(where + ": NumberOfCells is " + std::to_string(cells) + " but there is no Cells element");
    const std::string expected = "NumberOfCells " + std::to_string(cells);
    const std::string offsets_what = where + ": Cells DataArray 'offsets'";
    const std::vector<std::int64_t> offsets =
        read_integers(file, cell_array(file, *holder, "offsets", where), cells, offsets_what, expected);
    check_offsets(file, offsets, offsets_what);
    const std::vector<std::int64_t> types =
        read_integers(file, cell_array(file, *holder, "types", where), cells,
                      where + ": Cells DataArray 'types'", expected);
    const std::size_t links = std::size_t(offsets.back());
    const std::string connectivity_what = where + ": Cells DataArray 'connectivity'";
    const std::vector<std::int64_t> connectivity =
        read_integers(file, cell_array(file, *holder, "connectivity", where), links, connectivity_what,
                      "the last offset " + std::to_string(links));
    for (std::size_t k = 0; k < links; ++k)
      if (connectivity[k] < 0 || std::uint64_t(connectivity[k]) >= points)
        file.fail(connectivity_what + ": point index " + std::to_string(connectivity[k]) + " (entry " +
                  std::to_string(k) + ") outside [0, NumberOfPoints " + std::to_string(points) + ")");
    std::vector<std::int64_t> corners;
    for (std::size_t c = 0; c < cells; ++c) {
      const std::size_t begin = c == 0 ? 0 : std::size_t(offsets[c - 1]),
                        count = std::size_t(offsets[c]) - begin;
      if (types[c] < 0 || types[c] > 255)
        file.fail(where + ": cell " + std::to_string(c) + " has cell type " + std::to_string(types[c]) +
                  " outside [0, 255]");
      corners.assign(connectivity.begin() + std::ptrdiff_t(begin),
                     connectivity.begin() + std::ptrdiff_t(begin + count));
      for (std::int64_t& corner : corners) corner += std::int64_t(first);
      egk_cells::Shape shape;
      std::size_t nodes = 0;
      bool at_least = false;
      if (volume_cell(types[c], shape, nodes, at_least)) {
        if (at_least ? count < nodes : count != nodes)
          file.fail(where + ": cell " + std::to_string(c) + " of type " + std::to_string(types[c]) + " has " +
                    std::to_string(count) + " points, not " + (at_least ? "at least " : "") +
                    std::to_string(nodes));
        egk_cells::append_tetrahedra(shape, corners.data(), mesh.tets);
      }
      if (keep_cells) mesh.cells.add(corners.data(), corners.size(), mesh.tets.size());
    }
  }
  read_field(file, piece, choice, points, cells, where, mesh);
}

// ---- structured pieces ----------------------------------------------------------------------------------

struct Extent {
  long long low[3] = {0, 0, 0};
  std::size_t dims[3] = {1, 1, 1};
  std::size_t points() const { return dims[0] * dims[1] * dims[2]; }  // checked by extent_of
  std::size_t cells() const {
    std::size_t n = 1;
    for (std::size_t d : dims) n *= d > 1 ? d - 1 : 1;
    return n;
  }
};

// "x0 x1 y0 y1 z0 z1" with x0 <= x1 and so on; the point count must not overflow.
Extent extent_of(const File& file, const Element& element, const char* key, const std::string& where) {
  const std::string& text = required_attribute(file, element, key, where);
  AsciiNumbers numbers(text);
  std::string token;
  long long bounds[6];
  int n = 0;
  for (; numbers.next(token); ++n) {
    std::int64_t value = 0;
    if (n == 6 || !AsciiNumbers::to_integer(token, value) || value < -(1ll << 31) || value > (1ll << 31))
      n = 7;
    if (n == 7) break;
    bounds[n] = value;
  }
  if (n != 6) file.fail(where + ": " + key + " " + quoted(text) + " is not 6 integers within +-2^31");
  Extent extent;
  std::size_t total = 1;
  for (int a = 0; a < 3; ++a) {
    if (bounds[2 * a + 1] < bounds[2 * a])
      file.fail(where + ": " + key + " " + quoted(text) + " runs backwards");
    extent.low[a] = bounds[2 * a];
    extent.dims[a] = std::size_t(bounds[2 * a + 1] - bounds[2 * a] + 1);
    try {
      total = checked_product(total, extent.dims[a], "the point count");
    } catch (const std::runtime_error& error) {
      file.fail(where + ": " + key + ": " + error.what());
    }
  }
  return extent;
}

// Points made from a few numbers (.vtr coordinates, .vti origin and spacing) must be backed by the file:
// at most its size plus 8 per value of the piece's field (a grid has at most 8 points per cell), values
// that were decoded from the file (each at least a byte of it, or of its checked decompression).
void check_made_points(const File& file, const Extent& extent, std::size_t field_values,
                       const std::string& where) {
  const std::size_t points = extent.points();
  if (points / 8 > field_values && points - 8 * field_values > file.bytes.size())
    file.fail(where + ": its Extent makes " + std::to_string(points) + " points, more than a file of " +
              std::to_string(file.bytes.size()) + " bytes with a field of " + std::to_string(field_values) +
              " values describes");
}

void rectilinear_points(const File& file, const Element& piece, const Extent& extent,
                        const std::string& where, Mesh& mesh) {
  const Element* holder = file.tree.child(piece, "Coordinates");
  if (!holder) file.fail(where + ": no Coordinates element");
  const std::vector<const Element*> arrays = file.tree.children(*holder, "DataArray");
  if (arrays.size() != 3)
    file.fail(where + ": Coordinates has " + std::to_string(arrays.size()) + " DataArrays, not 3");
  std::vector<double> axis[3];
  for (int a = 0; a < 3; ++a) {
    const std::string what = where + ": Coordinates DataArray " + std::to_string(a);
    axis[a] = read_numbers(file, *arrays[std::size_t(a)], extent.dims[a],
                           components_of(file, *arrays[std::size_t(a)], what), false, what,
                           std::string("the Extent's ") + "xyz"[a] + " points");
  }
  mesh.points.reserve(mesh.points.size() + 3 * extent.points());
  for (std::size_t k = 0; k < extent.dims[2]; ++k)
    for (std::size_t j = 0; j < extent.dims[1]; ++j)
      for (std::size_t i = 0; i < extent.dims[0]; ++i)
        mesh.points.insert(mesh.points.end(), {axis[0][i], axis[1][j], axis[2][k]});
}

// x = Origin + Direction · (index × Spacing), index = the extent's (i, j, k); Direction row-major.
void image_points(const File& file, const Extent& extent, Mesh& mesh) {
  const Element& image = *file.dataset;
  const std::vector<double> origin = numbers_attribute(file, image, "Origin", 3, {0, 0, 0});
  const std::vector<double> spacing = numbers_attribute(file, image, "Spacing", 3, {1, 1, 1});
  const std::vector<double> direction =
      numbers_attribute(file, image, "Direction", 9, {1, 0, 0, 0, 1, 0, 0, 0, 1});
  mesh.points.reserve(mesh.points.size() + 3 * extent.points());
  for (std::size_t k = 0; k < extent.dims[2]; ++k)
    for (std::size_t j = 0; j < extent.dims[1]; ++j)
      for (std::size_t i = 0; i < extent.dims[0]; ++i) {
        const double step[3] = {double(extent.low[0] + (long long)i) * spacing[0],
                                double(extent.low[1] + (long long)j) * spacing[1],
                                double(extent.low[2] + (long long)k) * spacing[2]};
        for (int r = 0; r < 3; ++r)
          mesh.points.push_back(origin[r] + direction[3 * r] * step[0] + direction[3 * r + 1] * step[1] +
                                direction[3 * r + 2] * step[2]);
      }
}

// The cells of a structured block of points first.. (cell order i fastest; corners in voxel order over
// the axes with more than one point) and, when every axis has two points or more, its tetrahedra: the
// split of egk_context_set_structured with the parity of the block's corner in the whole grid, so that
// neighbouring pieces' faces match.
void structured_cells(const Extent& extent, std::size_t first, int parity, bool joined, bool keep_cells,
                      Mesh& mesh) {
  const std::size_t nx = extent.dims[0], ny = extent.dims[1], nz = extent.dims[2];
  const bool volume = nx >= 2 && ny >= 2 && nz >= 2 && (joined || keep_cells);
  if (volume) egk_cells::append_structured_block(nx, ny, nz, std::int64_t(first), mesh.tets, parity);
  if (!keep_cells) return;
  std::size_t tets_before = mesh.tets.size() - (volume ? 20 * extent.cells() : 0);
  std::vector<std::int64_t> corners;
  for (std::size_t k = 0; k < (nz > 1 ? nz - 1 : 1); ++k)
    for (std::size_t j = 0; j < (ny > 1 ? ny - 1 : 1); ++j)
      for (std::size_t i = 0; i < (nx > 1 ? nx - 1 : 1); ++i) {
        corners.clear();
        for (int c = 0; c < 8; ++c) {
          const std::size_t di = c & 1, dj = (c >> 1) & 1, dk = (c >> 2) & 1;
          if ((di && nx == 1) || (dj && ny == 1) || (dk && nz == 1)) continue;
          corners.push_back(std::int64_t(first + (i + di) + nx * ((j + dj) + ny * (k + dk))));
        }
        if (volume) tets_before += 20;
        mesh.cells.add(corners.data(), corners.size(), tets_before);
      }
}

int parity_of(const Extent& extent, const long long whole_low[3]) {
  const long long sum =
      (extent.low[0] - whole_low[0]) + (extent.low[1] - whole_low[1]) + (extent.low[2] - whole_low[2]);
  return int(((sum % 2) + 2) % 2);
}

void read_structured_piece(const File& file, const Element& piece, const FieldChoice& choice, bool keep_cells,
                           bool joined, const long long whole_low[3], const std::string& where, Mesh& mesh) {
  const Extent extent = extent_of(file, piece, "Extent", where);
  const std::size_t first = point_count(mesh);
  const auto& values = choice.on_cells ? mesh.cell_values : mesh.point_values;
  const std::size_t values_before = values.size();
  read_field(file, piece, choice, extent.points(), extent.cells(), where,
             mesh);  // first: it bounds the points
  if (file.type == "StructuredGrid") {
    read_points(file, piece, extent.points(), where, mesh);
  } else {
    check_made_points(file, extent, values.size() - values_before, where);
    if (file.type == "RectilinearGrid")
      rectilinear_points(file, piece, extent, where, mesh);
    else
      image_points(file, extent, mesh);
  }
  structured_cells(extent, first, parity_of(extent, whole_low), joined, keep_cells, mesh);
  std::copy(extent.dims, extent.dims + 3, mesh.dims);
}

// ---- files and parallel files
// --------------------------------------------------------------------------------

bool structured_type(const std::string& type) {
  return type == "StructuredGrid" || type == "RectilinearGrid" || type == "ImageData";
}

// Every Piece of a serial file, appended to the mesh (joined: with other files' pieces).
void read_pieces(const File& file, const FieldChoice& choice, bool keep_cells, bool joined,
                 const long long whole_low[3], const std::string& label, Mesh& mesh) {
  const std::vector<const Element*> pieces = file.tree.children(*file.dataset, "Piece");
  if (pieces.empty()) file.fail(file.type + " has no Piece");
  joined = joined || pieces.size() > 1;
  for (std::size_t p = 0; p < pieces.size(); ++p) {
    const std::string where = label + "Piece " + std::to_string(p);
    mesh.piece_first.push_back(point_count(mesh));
    if (structured_type(file.type))
      read_structured_piece(file, *pieces[p], choice, keep_cells, joined, whole_low, where, mesh);
    else
      read_unstructured_piece(file, *pieces[p], choice, keep_cells, where, mesh);
    ++mesh.pieces;
  }
}

// The field choice of a serial file: from its first piece's arrays.
FieldChoice serial_choice(const File& file, const char* variable) {
  const Element* piece = file.tree.child(*file.dataset, "Piece");
  if (!piece) file.fail(file.type + " has no Piece");
  return choose_field(file, arrays_of(file.tree, file.tree.child(*piece, "PointData"), "DataArray"),
                      arrays_of(file.tree, file.tree.child(*piece, "CellData"), "DataArray"), variable);
}

// A piece file's path: Source relative to the parallel file's folder (or absolute).
std::string piece_path(const std::string& parallel_path, const std::string& source) {
  if (!source.empty() && source[0] == '/') return source;
  const std::size_t slash = parallel_path.rfind('/');
  return slash == std::string::npos ? source : parallel_path.substr(0, slash + 1) + source;
}

void read_parallel(const File& file, const char* variable, FieldChoice& choice, Mesh& mesh) {
  const std::string serial = file.type.substr(1);
  choice =
      choose_field(file, arrays_of(file.tree, file.tree.child(*file.dataset, "PPointData"), "PDataArray"),
                   arrays_of(file.tree, file.tree.child(*file.dataset, "PCellData"), "PDataArray"), variable);
  const bool keep_cells = choice.any && choice.on_cells;
  long long whole_low[3] = {0, 0, 0};
  if (file.type == "PStructuredGrid" && file.dataset->attribute("WholeExtent")) {
    const Extent whole = extent_of(file, *file.dataset, "WholeExtent", file.type);
    std::copy(whole.low, whole.low + 3, whole_low);
  }
  const std::vector<const Element*> pieces = file.tree.children(*file.dataset, "Piece");
  if (pieces.empty()) file.fail(file.type + " has no Piece");
  for (std::size_t p = 0; p < pieces.size(); ++p) {
    const std::string label = "Piece " + std::to_string(p);
    const std::string path = piece_path(file.path, required_attribute(file, *pieces[p], "Source", label));
    File part;
    try {
      load(part, path);
    } catch (const Failure& failure) {
      const std::string message = failure.message.empty() ? egk_last_error_message() : failure.message;
      throw Failure{failure.status, file.path + ": " + label + ": " + message};
    }
    if (part.type != serial)
      part.fail("a piece of " + file.path + " is of type " + quoted(part.type) + ", not " + serial);
    read_pieces(part, choice, keep_cells, pieces.size() > 1, whole_low, "", mesh);
  }
}

// ---- joining --------------------------------------------------------------------------------------------

// Points that a piece shares with an earlier one kept once (never points within one piece: its cells tell
// its own coincident points apart): tetrahedra, cells and point values follow.
void merge_pieces(Mesh& mesh) {
  std::vector<std::int64_t> remap;
  const std::size_t before = point_count(mesh);
  egk_cells::merge_points_shared_between_pieces(mesh.points, mesh.piece_first, remap);
  for (std::int64_t& index : mesh.tets) index = remap[std::size_t(index)];
  for (std::int64_t& index : mesh.cells.corners) index = remap[std::size_t(index)];
  if (!mesh.point_values.empty()) {
    std::vector<double> values(point_count(mesh));
    std::vector<bool> set(values.size(), false);
    for (std::size_t p = 0; p < before; ++p) {
      const std::size_t to = std::size_t(remap[p]);
      if (!set[to]) values[to] = mesh.point_values[p], set[to] = true;
    }
    mesh.point_values = std::move(values);
  }
}

// Memory: each file's bytes are held while its pieces are decoded; a decoded array is at most its file's
// size times the compressor's ratio (checked from the headers before allocating), its doubles at most 8x
// its bytes; points made from extents are bounded by the same product.
egk_status read_vtk_xml_file(egk_context context, const char* path, const egk_read_options* options) {
  if (const egk_status refused = egk_read::refuse_steps(path, options, "VTK XML")) return refused;
  const bool centers = options && options->cell_data == EGK_CELL_DATA_CENTERS;
  const char* variable = options ? options->variable : nullptr;
  Mesh mesh;
  FieldChoice choice;
  try {
    File file;
    load(file, path);
    if (file.type == "PUnstructuredGrid" || file.type == "PStructuredGrid") {
      read_parallel(file, variable, choice, mesh);
    } else if (file.type == "UnstructuredGrid" || structured_type(file.type)) {
      choice = serial_choice(file, variable);
      long long whole_low[3] = {0, 0, 0};
      if (structured_type(file.type) && file.dataset->attribute("WholeExtent")) {
        const Extent whole = extent_of(file, *file.dataset, "WholeExtent", file.type);
        std::copy(whole.low, whole.low + 3, whole_low);
      }
      read_pieces(file, choice, choice.any && choice.on_cells, false, whole_low, "", mesh);
    } else {
      file.fail(
          "VTKFile type " + quoted(file.type) +
          " is not read (UnstructuredGrid, StructuredGrid, RectilinearGrid, ImageData, PUnstructuredGrid, "
          "PStructuredGrid)");
    }
    if (centers && (!choice.any || !choice.on_cells))
      file.fail(choice.any
                    ? "cell_data centers needs a field on cells; " + quoted(choice.name) + " is at the points"
                    : std::string("cell_data centers needs a field on cells; the file has none"),
                EGK_ERROR_INVALID_ARGUMENT);
    if (point_count(mesh) == 0) file.fail("no points");
    mesh.structured = structured_type(file.type) || file.type == "PStructuredGrid";
    if (mesh.pieces > 1 || !mesh.structured) mesh.dims[0] = mesh.dims[1] = mesh.dims[2] = 0;
    if (mesh.pieces == 1 && mesh.structured) mesh.tets_for_context = false;
    if (mesh.pieces > 1) merge_pieces(mesh);
    if (choice.any && choice.on_cells && !centers) {
      try {
        mesh.point_values = egk_cells::average_to_points(point_count(mesh), mesh.points.data(), mesh.cells,
                                                         mesh.tets, mesh.cell_values);
      } catch (const std::runtime_error& error) {
        file.fail(quoted(choice.name) + " is a cell field: " + error.what());
      }
    }
    if (centers) {
      for (std::size_t c = 0; c < mesh.cells.size(); ++c)
        if (mesh.cells.offsets[c + 1] == mesh.cells.offsets[c])
          file.fail("cell " + std::to_string(c) + " has no points, so cell_data centers gives it no point");
      std::vector<double> points;
      egk_cells::cell_centers(mesh.points.data(), mesh.cells, points);
      mesh.points = std::move(points);
      mesh.point_values = std::move(mesh.cell_values);
      mesh.tets_for_context = false;
      mesh.dims[0] = mesh.dims[1] = mesh.dims[2] = 0;
      if (point_count(mesh) == 0) file.fail("no cells, so cell_data centers gives no points");
    }
  } catch (const Failure& failure) {
    if (failure.message.empty()) return failure.status;
    return egk_plugin_error(failure.status, "%s", failure.message.c_str());
  }
  static const std::vector<std::int64_t> no_tets;
  return egk_read::fill_context(context, mesh.points.data(), mesh.points.data() + 1, mesh.points.data() + 2,
                                point_count(mesh), 3 * sizeof(double), mesh.point_values, mesh.dims,
                                mesh.tets_for_context ? mesh.tets : no_tets);
}

egk_status read_vtk_xml(egk_context context, const char* path, const egk_read_options* options) {
  return egk_read::guarded_read(read_vtk_xml_file, context, path, options);
}

const egk_reader_desc kReaders[] = {
    {"vtk_xml", "vtu;vts;vtr;vti;pvtu;pvts",
     "VTK XML (ascii/binary/appended, zlib/lz4/lzma): unstructured, structured, rectilinear, image, parallel",
     read_vtk_xml}};

}  // namespace

EGK_READER_PLUGIN(reader_plugin, "vtk_xml_reader", kReaders)
