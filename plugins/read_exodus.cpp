// Reader plugin: Exodus II files (Debian's libexodusii 6.02, netCDF underneath), 3-D only. Every node is a
// point; element blocks of tetrahedra, hexahedra, wedges and pyramids (higher-order ones by their corners)
// become tetrahedra, other blocks give their nodes only. Values: a nodal variable, or an element variable
// averaged to the points or as cell centres, at time step options->step. The library runs in a child
// process (read_isolated.hpp).
#include <exodusII.h>

#include <cctype>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "egk/egk_plugin.h"
#include "read_cells.hpp"
#include "read_common.hpp"
#include "read_isolated.hpp"

namespace {

using egk_cells::CellList;
using egk_cells::Shape;
using egk_isolated::fail;
using egk_isolated::Mesh;

constexpr int kNameLength = 256;

// A library call that failed: its own last message (ex_get_err) goes into ours.
void check(int code, const std::string& what) {
  if (code >= 0) return;
  const char* message = nullptr;
  const char* function = nullptr;
  int error = 0;
  ex_get_err(&message, &function, &error);
  fail(what + ": " + egk_isolated::library_message(message));
}

struct File {
  int id = -1;
  ~File() {
    if (id >= 0) ex_close(id);
  }
};

struct Block {
  int64_t id = 0, count = 0, nodes_per_element = 0;
  std::string type;
};

// The corner shape of an element type name (TETRA, TET4, TETRA10, HEX8, HEX27, WEDGE15, PYRAMID5, ...).
bool volume_shape(const std::string& type, Shape& shape) {
  std::string upper;
  for (char c : type) upper += char(std::toupper(static_cast<unsigned char>(c)));
  if (upper.rfind("TET", 0) == 0) return shape = Shape::kTetra, true;
  if (upper.rfind("HEX", 0) == 0) return shape = Shape::kHexahedron, true;
  if (upper.rfind("WEDGE", 0) == 0) return shape = Shape::kWedge, true;
  if (upper.rfind("PYRA", 0) == 0) return shape = Shape::kPyramid, true;
  return false;
}

std::vector<std::string> variable_names(int exo, ex_entity_type kind, std::uint64_t file_size) {
  int count = 0;
  check(ex_get_variable_param(exo, kind, &count), "cannot count the variables");
  if (count < 0) fail("a negative variable count");
  egk_isolated::bounded_product(std::uint64_t(count), 1, file_size, "variables");
  std::vector<std::vector<char>> storage(std::size_t(count), std::vector<char>(kNameLength + 1, '\0'));
  std::vector<char*> pointers;
  for (auto& name : storage) pointers.push_back(name.data());
  if (count > 0)
    check(ex_get_variable_names(exo, kind, count, pointers.data()), "cannot read the variable names");
  std::vector<std::string> names;
  for (auto& name : storage) names.emplace_back(name.data());
  return names;
}

// The time step asked for (0-based; -1 = the last), checked against the file's count.
int choose_step(int exo, const egk_read_options* options) {
  const int64_t steps = ex_inquire_int(exo, EX_INQ_TIME);
  const int asked = options ? options->step : 0;
  if (steps < 0) fail("cannot count the time steps");
  if (asked == -1) return steps > 0 ? int(steps - 1) : 0;
  if (asked < 0 || (asked >= steps && !(asked == 0 && steps == 0)))
    fail(EGK_ERROR_INVALID_ARGUMENT, "step " + std::to_string(asked) + " does not exist: the file has " +
                                         std::to_string(steps) + " time steps (0 to " +
                                         std::to_string(steps - 1) + ")");
  return asked;
}

std::vector<Block> read_blocks(int exo, int64_t block_count, int64_t nodes, std::uint64_t file_size) {
  egk_isolated::bounded_product(std::uint64_t(block_count), 4, file_size, "element blocks");
  std::vector<int64_t> ids(static_cast<std::size_t>(block_count));
  if (block_count > 0) check(ex_get_ids(exo, EX_ELEM_BLOCK, ids.data()), "cannot read the element block ids");
  std::vector<Block> blocks;
  for (int64_t id : ids) {
    char type[kNameLength + 1] = {0};
    int64_t count = 0, per_element = 0, edges = 0, faces = 0, attributes = 0;
    const std::string which = "element block " + std::to_string(id);
    check(ex_get_block(exo, EX_ELEM_BLOCK, id, type, &count, &per_element, &edges, &faces, &attributes),
          "cannot read " + which);
    if (count < 0 || per_element < 0) fail(which + " has a negative count");
    blocks.push_back({id, count, per_element, type});
    (void)nodes;
  }
  return blocks;
}

// The volume elements of a block as cells and tetrahedra (every node a corner for cell fields).
void read_cells(int exo, const Block& block, int64_t nodes, std::uint64_t file_size,
                std::vector<int64_t>& tets, CellList& cells) {
  Shape shape;
  const std::string which =
      "element block " + std::to_string(block.id) + " (" + egk_read::printable(block.type) + ")";
  if (!volume_shape(block.type, shape) || block.count == 0) return;
  const std::size_t per_element = std::size_t(block.nodes_per_element);
  if (per_element < egk_cells::corner_count(shape) || per_element > 64)
    fail(which + " has " + std::to_string(per_element) + " nodes per element");
  const std::size_t entries =
      egk_isolated::bounded_product(std::uint64_t(block.count), per_element, file_size / 4, which.c_str());
  std::vector<int64_t> connectivity(entries);
  check(ex_get_conn(exo, EX_ELEM_BLOCK, block.id, connectivity.data(), nullptr, nullptr),
        "cannot read " + which);
  for (std::size_t e = 0; e < std::size_t(block.count); ++e) {
    int64_t* corners = connectivity.data() + e * per_element;
    for (std::size_t v = 0; v < per_element; ++v) {
      if (corners[v] < 1 || corners[v] > nodes)
        fail(which + ": element " + std::to_string(e + 1) + " has node " + std::to_string(corners[v]) +
             " outside [1, " + std::to_string(nodes) + "]");
      --corners[v];
    }
    egk_cells::append_tetrahedra(shape, corners, tets);
    cells.add(corners, per_element, tets.size());
  }
}

// The element variable's values on every volume block, in cell order.
std::vector<double> read_element_values(int exo, int step, int variable, const std::string& name,
                                        const std::vector<Block>& blocks, int variable_count) {
  std::vector<int> truth(blocks.size() * std::size_t(variable_count), 1);
  if (!blocks.empty() && variable_count > 0)
    check(ex_get_truth_table(exo, EX_ELEM_BLOCK, int(blocks.size()), variable_count, truth.data()),
          "cannot read the element variable table");
  std::vector<double> values;
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    Shape shape;
    if (!volume_shape(blocks[b].type, shape) || blocks[b].count == 0) continue;
    if (!truth[b * std::size_t(variable_count) + std::size_t(variable)])
      fail("element variable " + egk_read::printable(name) + " is not defined on element block " +
           std::to_string(blocks[b].id));
    const std::size_t first = values.size();
    values.resize(first + std::size_t(blocks[b].count));
    check(ex_get_var(exo, step + 1, EX_ELEM_BLOCK, variable + 1, blocks[b].id, blocks[b].count,
                     values.data() + first),
          "cannot read element variable " + egk_read::printable(name));
  }
  return values;
}

void read_exodus_mesh(const char* path, const egk_read_options* options, std::uint64_t file_size,
                      Mesh& mesh) {
  ex_opts(0);  // neither abort nor print on errors: they come back as codes
  int cpu_word = 8, io_word = 0;
  float version = 0;
  File file;
  file.id = ex_open(path, EX_READ, &cpu_word, &io_word, &version);
  check(file.id, "the Exodus II library cannot open it");
  const int exo = file.id;
  ex_set_int64_status(exo, EX_ALL_INT64_API);
  ex_set_max_name_length(exo, kNameLength);
  char title[MAX_LINE_LENGTH + 1] = {0};
  int64_t dims = 0, nodes = 0, elements = 0, block_count = 0, node_sets = 0, side_sets = 0;
  check(ex_get_init(exo, title, &dims, &nodes, &elements, &block_count, &node_sets, &side_sets),
        "cannot read the file's parameters");
  if (dims != 3) fail("the file is " + std::to_string(dims) + "-D: egk reads 3-D Exodus II files only");
  if (nodes < 1) fail("the file has no nodes");
  egk_isolated::bounded_product(std::uint64_t(nodes), 12, file_size, "nodes");  // 3 coordinates of >= 4 bytes

  std::vector<double> x(static_cast<std::size_t>(nodes)), y(x.size()), z(x.size());
  check(ex_get_coord(exo, x.data(), y.data(), z.data()), "cannot read the coordinates");
  mesh.points.resize(3 * x.size());
  for (std::size_t p = 0; p < x.size(); ++p)
    mesh.points[3 * p] = x[p], mesh.points[3 * p + 1] = y[p], mesh.points[3 * p + 2] = z[p];

  const std::vector<Block> blocks = read_blocks(exo, block_count, nodes, file_size);
  CellList cells;
  for (const Block& block : blocks) read_cells(exo, block, nodes, file_size, mesh.tets, cells);

  const int step = choose_step(exo, options);
  const std::vector<std::string> nodal = variable_names(exo, EX_NODAL, file_size);
  const std::vector<std::string> element = variable_names(exo, EX_ELEM_BLOCK, file_size);
  std::vector<std::string> names = nodal;
  names.insert(names.end(), element.begin(), element.end());
  const bool centers = options && options->cell_data == EGK_CELL_DATA_CENTERS;
  long chosen = egk_isolated::find_variable(options ? options->variable : nullptr, names, "variable");
  if (chosen < 0) {
    if (centers && element.empty())
      fail(EGK_ERROR_INVALID_ARGUMENT, "cell_data centers: the file has no element variable");
    chosen = centers || nodal.empty() ? (element.empty() ? -1 : long(nodal.size())) : 0;
  }
  if (chosen < 0) return;  // no variables: points (and cells) only
  const int64_t steps = ex_inquire_int(exo, EX_INQ_TIME);
  if (steps < 1)
    fail("variable " + egk_read::printable(names[std::size_t(chosen)]) + " has no time step to read");
  if (std::size_t(chosen) < nodal.size()) {
    if (centers)
      fail(EGK_ERROR_INVALID_ARGUMENT, "variable " + egk_read::printable(nodal[std::size_t(chosen)]) +
                                           " is nodal: cell_data centers does not apply");
    mesh.values.resize(std::size_t(nodes));
    check(ex_get_var(exo, step + 1, EX_NODAL, int(chosen) + 1, 1, nodes, mesh.values.data()),
          "cannot read nodal variable " + egk_read::printable(nodal[std::size_t(chosen)]));
    return;
  }
  const int variable = int(std::size_t(chosen) - nodal.size());
  const std::vector<double> cell_values =
      read_element_values(exo, step, variable, element[std::size_t(variable)], blocks, int(element.size()));
  egk_isolated::apply_cell_field(mesh, cells, cell_values, centers);
}

// The netCDF signatures: classic CDF1/CDF2/CDF5, or netCDF-4 (HDF5).
bool has_netcdf_signature(const std::vector<unsigned char>& head) {
  if (egk_isolated::has_hdf5_signature(head)) return true;
  return head.size() >= 4 && head[0] == 'C' && head[1] == 'D' && head[2] == 'F' &&
         (head[3] == 1 || head[3] == 2 || head[3] == 5);
}

// Memory: every count the library reports is checked against the file's size before anything is
// allocated for it (12 bytes per node, 4 per connectivity entry, uncompressed), so the child's arrays stay
// within a small multiple of the file; the parent bounds the answer the same way.
egk_status read_exodus_file(egk_context context, const char* path, const egk_read_options* options) {
  std::uint64_t size = 0;
  std::vector<unsigned char> head(8);
  if (const egk_status status = egk_isolated::inspect_file(path, size, head)) return status;
  if (!has_netcdf_signature(head))
    return egk_plugin_error(
        EGK_ERROR_FORMAT, "%s: not an Exodus II file (no netCDF signature: '%s')", path,
        egk_read::printable(reinterpret_cast<const char*>(head.data()), head.size()).c_str());
  return egk_isolated::read_isolated(context, path, "Exodus II", size,
                                     [&](Mesh& mesh) { read_exodus_mesh(path, options, size, mesh); });
}

egk_status read_exodus(egk_context context, const char* path, const egk_read_options* options) {
  return egk_read::guarded_read(read_exodus_file, context, path, options);
}

const egk_reader_desc kReaders[] = {
    {"exodus", "exo;e;ex2;exii;g",
     "Exodus II (netCDF), 3-D: element blocks as tetrahedra, nodal/element variables at a time step",
     read_exodus}};

}  // namespace

EGK_READER_PLUGIN(reader_plugin, "exodus_reader", kReaders)
