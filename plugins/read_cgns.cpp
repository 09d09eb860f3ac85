// Reader plugin: CGNS files (Debian's libcgns 3.4: HDF5 and ADF), the first base of cell dimension 3.
// One structured zone: its points in i-fastest order with their dimensions (meshed as a structured grid,
// exactly as a PLOT3D grid). Several zones, or unstructured ones: one point set with tetrahedra (structured
// blocks split as the structured grid is, volume elements by their corners, every node kept), points that
// zones share kept once. Values: a FlowSolution field at Vertex, or at CellCenter averaged to the points or
// as cell centres. The library runs in a child process (read_isolated.hpp).
#include <cgnslib.h>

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

// A library call that failed: its own message (cg_get_error) goes into ours.
void check(int code, const std::string& what) {
  if (code != CG_OK) fail(what + ": " + egk_isolated::library_message(cg_get_error()));
}

struct File {
  int fn = -1;
  ~File() {
    if (fn >= 0) cg_close(fn);
  }
};

struct Zone {
  int index = 0;
  bool structured = false;
  std::size_t dims[3] = {0, 0, 0};  // structured: vertices along i, j, k
  std::size_t vertices = 0, cells = 0;
};

// A field of a FlowSolution at Vertex or CellCenter.
struct Field {
  std::string name;
  int solution = 0;
  bool on_cells = false;
};

// The first base whose cells are 3-D (physical dimension 3).
int find_base(int fn) {
  int bases = 0;
  check(cg_nbases(fn, &bases), "cannot count the bases");
  for (int b = 1; b <= bases; ++b) {
    char name[40] = {0};
    int cell_dim = 0, phys_dim = 0;
    check(cg_base_read(fn, b, name, &cell_dim, &phys_dim), "cannot read base " + std::to_string(b));
    if (cell_dim == 3 && phys_dim == 3) return b;
  }
  fail("no base of cell and physical dimension 3 among its " + std::to_string(bases) +
       " bases (2-D and surface data are not read)");
}

Zone read_zone(int fn, int base, int z, std::uint64_t file_size) {
  Zone zone;
  zone.index = z;
  ZoneType_t type = ZoneTypeNull;
  check(cg_zone_type(fn, base, z, &type), "cannot read the type of zone " + std::to_string(z));
  char name[40] = {0};
  cgsize_t size[9] = {0};
  int index_dim = 0;
  check(cg_index_dim(fn, base, z, &index_dim), "cannot read zone " + std::to_string(z));
  const std::string which = "zone " + std::to_string(z);
  if (type == Structured) {
    if (index_dim != 3) fail(which + " is structured with " + std::to_string(index_dim) + " indices, not 3");
    check(cg_zone_read(fn, base, z, name, size), "cannot read " + which);
    zone.structured = true;
    for (int a = 0; a < 3; ++a) {
      if (size[a] < 1) fail(which + " has " + std::to_string(size[a]) + " vertices along an axis");
      zone.dims[a] = std::size_t(size[a]);
    }
    const std::size_t plane =
        egk_isolated::bounded_product(zone.dims[0], zone.dims[1], file_size, which.c_str());
    zone.vertices = egk_isolated::bounded_product(plane, zone.dims[2], file_size, which.c_str());
    zone.cells = (zone.dims[0] - 1) * (zone.dims[1] - 1) * (zone.dims[2] - 1);
  } else if (type == Unstructured) {
    check(cg_zone_read(fn, base, z, name, size), "cannot read " + which);
    if (size[0] < 1 || size[1] < 0) fail(which + " has " + std::to_string(size[0]) + " vertices");
    zone.vertices = std::size_t(size[0]);
    zone.cells = std::size_t(size[1]);
  } else {
    fail(which + " is neither structured nor unstructured");
  }
  // every coordinate takes at least 4 bytes of the file (uncompressed data)
  egk_isolated::bounded_product(zone.vertices, 12, file_size, (which + " coordinates").c_str());
  egk_isolated::bounded_product(zone.cells, 4, file_size, (which + " cells").c_str());
  return zone;
}

// The range of a zone's vertices (or cells), 1-based, for the library's partial reads.
void whole_range(const Zone& zone, bool cells, cgsize_t rmin[3], cgsize_t rmax[3]) {
  for (int a = 0; a < 3; ++a) rmin[a] = 1, rmax[a] = 1;
  if (!zone.structured) {
    rmax[0] = cgsize_t(cells ? zone.cells : zone.vertices);
    return;
  }
  for (int a = 0; a < 3; ++a) rmax[a] = cgsize_t(zone.dims[a] - (cells ? 1 : 0));
}

// The zone's points appended to points (xyz interleaved), from CoordinateX, CoordinateY, CoordinateZ.
void read_points(int fn, int base, const Zone& zone, std::vector<double>& points) {
  int count = 0;
  check(cg_ncoords(fn, base, zone.index, &count),
        "cannot count the coordinates of zone " + std::to_string(zone.index));
  static const char* const kNames[3] = {"CoordinateX", "CoordinateY", "CoordinateZ"};
  bool found[3] = {false, false, false};
  for (int c = 1; c <= count; ++c) {
    DataType_t type = DataTypeNull;
    char name[40] = {0};
    check(cg_coord_info(fn, base, zone.index, c, &type, name), "cannot read a coordinate's name");
    for (int a = 0; a < 3; ++a) found[a] = found[a] || std::strcmp(name, kNames[a]) == 0;
  }
  for (int a = 0; a < 3; ++a)
    if (!found[a])
      fail("zone " + std::to_string(zone.index) + " has no " + kNames[a] +
           " (only Cartesian coordinates are read)");
  cgsize_t rmin[3], rmax[3];
  whole_range(zone, false, rmin, rmax);
  std::vector<double> axis(zone.vertices);
  const std::size_t first = points.size();
  points.resize(first + 3 * zone.vertices);
  for (int a = 0; a < 3; ++a) {
    check(cg_coord_read(fn, base, zone.index, kNames[a], RealDouble, rmin, rmax, axis.data()),
          std::string("cannot read ") + kNames[a] + " of zone " + std::to_string(zone.index));
    for (std::size_t p = 0; p < zone.vertices; ++p) points[first + 3 * p + a] = axis[p];
  }
}

// The zone's Vertex fields, then its CellCenter fields (other locations are not read).
std::vector<Field> list_fields(int fn, int base, int z) {
  int solutions = 0;
  check(cg_nsols(fn, base, z, &solutions), "cannot count the FlowSolutions of zone " + std::to_string(z));
  std::vector<Field> fields;
  for (bool cells : {false, true})
    for (int s = 1; s <= solutions; ++s) {
      char solution_name[40] = {0};
      GridLocation_t location = GridLocationNull;
      check(cg_sol_info(fn, base, z, s, solution_name, &location),
            "cannot read FlowSolution " + std::to_string(s));
      if (location != (cells ? CellCenter : Vertex)) continue;
      int count = 0;
      check(cg_nfields(fn, base, z, s, &count),
            "cannot count the fields of " + egk_read::printable(solution_name));
      for (int f = 1; f <= count; ++f) {
        DataType_t type = DataTypeNull;
        char name[40] = {0};
        check(cg_field_info(fn, base, z, s, f, &type, name), "cannot read a field's name");
        fields.push_back({name, s, cells});
      }
    }
  return fields;
}

// The field asked for (options->variable: a name or an index into list_fields), else the first Vertex
// field (the first CellCenter one for cell_data centers, or when there is no Vertex field). nullptr: none.
const Field* choose_field(const std::vector<Field>& fields, const egk_read_options* options) {
  const bool centers = options && options->cell_data == EGK_CELL_DATA_CENTERS;
  std::vector<std::string> names;
  for (const auto& field : fields) names.push_back(field.name);
  const long asked =
      egk_isolated::find_variable(options ? options->variable : nullptr, names, "FlowSolution field");
  const Field* chosen = nullptr;
  if (asked >= 0) {
    chosen = &fields[std::size_t(asked)];
  } else {
    for (const auto& field : fields)
      if (field.on_cells == centers) {
        chosen = &field;
        break;
      }
    if (!chosen && !centers && !fields.empty()) chosen = &fields.front();
    if (!chosen && centers)
      fail(EGK_ERROR_INVALID_ARGUMENT, "cell_data centers: the file has no CellCenter field");
  }
  if (chosen && centers && !chosen->on_cells)
    fail(EGK_ERROR_INVALID_ARGUMENT, "field " + egk_read::printable(chosen->name) +
                                         " is at the vertices: cell_data centers does not apply");
  return chosen;
}

// The chosen field's values in zone z (found there by name and location), appended to values.
void read_field(int fn, int base, const Zone& zone, const Field& chosen, std::vector<double>& values) {
  const std::vector<Field> fields = list_fields(fn, base, zone.index);
  const Field* field = nullptr;
  for (const auto& candidate : fields)
    if (candidate.name == chosen.name && candidate.on_cells == chosen.on_cells) {
      field = &candidate;
      break;
    }
  if (!field)
    fail("zone " + std::to_string(zone.index) + " has no field " + egk_read::printable(chosen.name) +
         " at the same location as the first zone's");
  int data_dim = 0;
  cgsize_t dim_values[3] = {0, 0, 0};
  check(cg_sol_size(fn, base, zone.index, field->solution, &data_dim, dim_values),
        "cannot size a FlowSolution");
  cgsize_t rmin[3], rmax[3];
  whole_range(zone, chosen.on_cells, rmin, rmax);
  const int dims = zone.structured ? 3 : 1;
  bool same = data_dim == dims;
  for (int a = 0; a < dims && same; ++a) same = dim_values[a] == rmax[a];
  if (!same)
    fail("field " + egk_read::printable(chosen.name) + " of zone " + std::to_string(zone.index) +
         " is not sized as the zone's " + (chosen.on_cells ? "cells" : "vertices") +
         " (rind planes are not read)");
  const std::size_t count = chosen.on_cells ? zone.cells : zone.vertices;
  const std::size_t first = values.size();
  values.resize(first + count);
  check(cg_field_read(fn, base, zone.index, field->solution, chosen.name.c_str(), RealDouble, rmin, rmax,
                      values.data() + first),
        "cannot read field " + egk_read::printable(chosen.name));
}

// The structured zone's cells (voxel corner order) with their tetrahedra (the structured grid's split).
void add_structured_cells(const Zone& zone, int64_t first, std::vector<int64_t>& tets, CellList& cells) {
  const std::size_t tets_before = tets.size();
  egk_cells::append_structured_block(zone.dims[0], zone.dims[1], zone.dims[2], first, tets);
  const std::size_t nx = zone.dims[0], ny = zone.dims[1];
  std::size_t c = 0;
  for (std::size_t k = 0; k + 1 < zone.dims[2]; ++k)
    for (std::size_t j = 0; j + 1 < ny; ++j)
      for (std::size_t i = 0; i + 1 < nx; ++i, ++c) {
        int64_t corner[8];
        for (int v = 0; v < 8; ++v)
          corner[v] =
              first + int64_t((i + (v & 1)) + nx * ((j + ((v >> 1) & 1)) + ny * (k + ((v >> 2) & 1))));
        cells.add(corner, 8, tets_before + 20 * (c + 1));  // 5 tetrahedra per cell, in cell order
      }
}

// The corner shape of a volume element type; false for other elements (faces, edges, polyhedra).
bool volume_shape(int type, Shape& shape) {
  switch (type) {
    case TETRA_4:
    case TETRA_10:
    case TETRA_16:
    case TETRA_20:
    case TETRA_22:
    case TETRA_34:
    case TETRA_35:
      return shape = Shape::kTetra, true;
    case PYRA_5:
    case PYRA_13:
    case PYRA_14:
    case PYRA_21:
    case PYRA_29:
    case PYRA_30:
    case PYRA_P4_29:
      return shape = Shape::kPyramid, true;
    case PENTA_6:
    case PENTA_15:
    case PENTA_18:
    case PENTA_24:
    case PENTA_38:
    case PENTA_40:
      return shape = Shape::kWedge, true;
    case HEXA_8:
    case HEXA_20:
    case HEXA_27:
    case HEXA_32:
    case HEXA_56:
    case HEXA_64:
      return shape = Shape::kHexahedron, true;
    default:
      return false;
  }
}

int nodes_of(int type, const std::string& where) {
  int npe = 0;
  if (type <= ElementTypeUserDefined || type == MIXED || cg_npe(ElementType_t(type), &npe) != CG_OK ||
      npe <= 0)
    fail(where + " has element type " + std::to_string(type) + ", which has no fixed node count");
  return npe;
}

// One element of a section: a volume element becomes a cell (every node a corner for cell fields) and its
// corner split; element_number is the element's number in the zone (its cell-field index + 1).
void add_element(const Zone& zone, int64_t first, int type, const cgsize_t* nodes, int npe,
                 cgsize_t element_number, std::vector<int64_t>& tets, CellList& cells,
                 std::vector<std::size_t>& cell_numbers) {
  Shape shape;
  if (!volume_shape(type, shape)) return;
  if (std::size_t(npe) < egk_cells::corner_count(shape))
    fail("element " + std::to_string(element_number) + " has too few nodes");
  int64_t corners[64];
  for (int v = 0; v < npe && v < 64; ++v) {
    if (nodes[v] < 1 || std::size_t(nodes[v]) > zone.vertices)
      fail("zone " + std::to_string(zone.index) + ": element " + std::to_string(element_number) +
           " has vertex " + std::to_string(nodes[v]) + " outside [1, " + std::to_string(zone.vertices) + "]");
    corners[v] = first + int64_t(nodes[v]) - 1;
  }
  egk_cells::append_tetrahedra(shape, corners, tets);
  cells.add(corners, std::size_t(npe < 64 ? npe : 64), tets.size());
  cell_numbers.push_back(std::size_t(element_number - 1));
}

// The zone's element sections: volume elements (also inside MIXED sections) as cells and tetrahedra.
void read_sections(int fn, int base, const Zone& zone, int64_t first, std::uint64_t file_size,
                   std::vector<int64_t>& tets, CellList& cells, std::vector<std::size_t>& cell_numbers) {
  int sections = 0;
  check(cg_nsections(fn, base, zone.index, &sections),
        "cannot count the sections of zone " + std::to_string(zone.index));
  for (int s = 1; s <= sections; ++s) {
    char name[40] = {0};
    ElementType_t type = ElementTypeNull;
    cgsize_t start = 0, end = 0;
    int boundary = 0, parent_flag = 0;
    check(cg_section_read(fn, base, zone.index, s, name, &type, &start, &end, &boundary, &parent_flag),
          "cannot read section " + std::to_string(s));
    const std::string where = "zone " + std::to_string(zone.index) + " section " + egk_read::printable(name);
    if (type == NGON_n || type == NFACE_n) continue;  // polygons and polyhedra: their points only
    if (type != MIXED) {
      Shape shape;
      if (!volume_shape(type, shape)) continue;  // faces, edges, nodes: boundary data
    }
    cgsize_t size = 0;
    check(cg_ElementDataSize(fn, base, zone.index, s, &size), "cannot size " + where);
    if (start < 1 || end < start)
      fail(where + " numbers its elements " + std::to_string(start) + " to " + std::to_string(end));
    egk_isolated::bounded_product(std::uint64_t(size < 0 ? 0 : size), sizeof(cgsize_t), file_size,
                                  where.c_str());
    if (size < 0) fail(where + " has a negative size");
    const std::uint64_t elements = std::uint64_t(end - start) + 1;
    std::vector<cgsize_t> data(std::size_t(size) + 1);
    if (type != MIXED) {
      const int npe = nodes_of(type, where);
      if (elements * std::uint64_t(npe) != std::uint64_t(size))
        fail(where + " holds " + std::to_string(size) + " entries for " + std::to_string(elements) +
             " elements of " + std::to_string(npe) + " nodes");
      check(cg_elements_read(fn, base, zone.index, s, data.data(), nullptr), "cannot read " + where);
      for (std::uint64_t e = 0; e < elements; ++e)
        add_element(zone, first, type, data.data() + e * std::uint64_t(npe), npe, start + cgsize_t(e), tets,
                    cells, cell_numbers);
      continue;
    }
    // MIXED: each element's type, then its nodes; ElementStartOffset gives where each element starts
    egk_isolated::bounded_product(elements + 1, sizeof(cgsize_t), file_size, where.c_str());
    std::vector<cgsize_t> offsets(std::size_t(elements) + 1);
    check(cg_poly_elements_read(fn, base, zone.index, s, data.data(), offsets.data(), nullptr),
          "cannot read " + where);
    if (offsets[0] != 0 || offsets[std::size_t(elements)] != size)
      fail(where + ": ElementStartOffset does not run from 0 to the section's " + std::to_string(size) +
           " entries");
    for (std::uint64_t e = 0; e < elements; ++e) {
      const cgsize_t number = start + cgsize_t(e), begin = offsets[std::size_t(e)],
                     stop = offsets[std::size_t(e) + 1];
      if (begin < 0 || stop <= begin || stop > size)
        fail(where + ": element " + std::to_string(number) + " has offsets " + std::to_string(begin) +
             " to " + std::to_string(stop));
      const int element_type = int(data[std::size_t(begin)]);
      const int npe = nodes_of(element_type, where + " element " + std::to_string(number));
      if (npe != stop - begin - 1)
        fail(where + ": element " + std::to_string(number) + " of type " + std::to_string(element_type) +
             " has " + std::to_string(stop - begin - 1) + " nodes, not " + std::to_string(npe));
      add_element(zone, first, element_type, data.data() + begin + 1, npe, number, tets, cells, cell_numbers);
    }
  }
}

// Points that a zone shares with an earlier one kept once (never points within one zone): tetrahedra and
// cells follow, values keep the first copy's. zone_first[z]: the index of zone z's first point.
void merge_zones(Mesh& mesh, CellList& cells, const std::vector<std::size_t>& zone_first) {
  std::vector<int64_t> remap;
  egk_cells::merge_points_shared_between_pieces(mesh.points, zone_first, remap);
  for (auto& index : mesh.tets) index = remap[std::size_t(index)];
  for (auto& index : cells.corners) index = remap[std::size_t(index)];
  if (mesh.values.empty()) return;
  std::vector<double> values(mesh.points.size() / 3);
  std::vector<bool> seen(values.size(), false);
  for (std::size_t p = 0; p < remap.size(); ++p)
    if (!seen[std::size_t(remap[p])])
      seen[std::size_t(remap[p])] = true, values[std::size_t(remap[p])] = mesh.values[p];
  mesh.values = std::move(values);
}

void read_cgns_mesh(const char* path, const egk_read_options* options, std::uint64_t file_size, Mesh& mesh) {
  File file;
  check(cg_open(path, CG_MODE_READ, &file.fn), "the CGNS library cannot open it");
  const int base = find_base(file.fn);
  int zone_count = 0;
  check(cg_nzones(file.fn, base, &zone_count), "cannot count the zones");
  if (zone_count < 1) fail("the first 3-D base has no zones");
  std::vector<Zone> zones;
  for (int z = 1; z <= zone_count; ++z) zones.push_back(read_zone(file.fn, base, z, file_size));
  const std::vector<Field> fields = list_fields(file.fn, base, 1);
  const Field* field = choose_field(fields, options);
  const bool one_block = zones.size() == 1 && zones[0].structured;
  const bool on_cells = field && field->on_cells;

  CellList cells;
  std::vector<double> cell_values;
  std::vector<std::size_t> cell_numbers;  // per cell: its index in its zone's CellCenter field
  std::vector<std::size_t> zone_first;
  for (const Zone& zone : zones) {
    const int64_t first = int64_t(mesh.points.size() / 3);
    zone_first.push_back(std::size_t(first));
    read_points(file.fn, base, zone, mesh.points);
    std::vector<double> zone_values;
    if (field) read_field(file.fn, base, zone, *field, zone_values);
    cell_numbers.clear();
    if (zone.structured) {
      if (!one_block || on_cells) add_structured_cells(zone, first, mesh.tets, cells);
      for (std::size_t c = 0; c < zone.cells && on_cells; ++c) cell_numbers.push_back(c);
    } else {
      read_sections(file.fn, base, zone, first, file_size, mesh.tets, cells, cell_numbers);
    }
    if (!on_cells) {
      mesh.values.insert(mesh.values.end(), zone_values.begin(), zone_values.end());
      continue;
    }
    for (std::size_t number : cell_numbers) {
      if (number >= zone_values.size())
        fail("zone " + std::to_string(zone.index) + ": element " + std::to_string(number + 1) +
             " has no value in the " + std::to_string(zone_values.size()) + " of the CellCenter field");
      cell_values.push_back(zone_values[number]);
    }
  }
  if (zones.size() > 1) merge_zones(mesh, cells, zone_first);
  if (one_block)
    for (int a = 0; a < 3; ++a) mesh.dims[a] = zones[0].dims[a];
  if (on_cells)
    egk_isolated::apply_cell_field(mesh, cells, cell_values,
                                   options && options->cell_data == EGK_CELL_DATA_CENTERS);
  if (one_block && mesh.dims[0] != 0) mesh.tets.clear();  // the structured dimensions mesh it
}

// Memory: every count the library reports is checked against the file's size before anything is
// allocated for it (coordinates 12 bytes per vertex, element data 4 bytes per entry, uncompressed), so
// the child's arrays stay within a small multiple of the file; the parent bounds the answer the same way.
egk_status read_cgns_file(egk_context context, const char* path, const egk_read_options* options) {
  if (options && options->step != 0 && options->step != -1)
    return egk_plugin_error(
        EGK_ERROR_INVALID_ARGUMENT,
        "%s: egk reads one FlowSolution per field from a CGNS file: step %d does not exist (use 0)", path,
        options->step);
  std::uint64_t size = 0;
  std::vector<unsigned char> head(64);
  if (const egk_status status = egk_isolated::inspect_file(path, size, head)) return status;
  static const char kAdf[] = "@(#)ADF Database";
  const bool adf = head.size() >= sizeof kAdf - 1 && std::memcmp(head.data(), kAdf, sizeof kAdf - 1) == 0;
  if (!egk_isolated::has_hdf5_signature(head) && !adf)
    return egk_plugin_error(
        EGK_ERROR_FORMAT, "%s: not a CGNS file (neither the HDF5 nor the ADF signature: '%s')", path,
        egk_read::printable(reinterpret_cast<const char*>(head.data()), head.size() < 8 ? head.size() : 8)
            .c_str());
  return egk_isolated::read_isolated(context, path, "CGNS", size,
                                     [&](Mesh& mesh) { read_cgns_mesh(path, options, size, mesh); });
}

egk_status read_cgns(egk_context context, const char* path, const egk_read_options* options) {
  return egk_read::guarded_read(read_cgns_file, context, path, options);
}

const egk_reader_desc kReaders[] = {
    {"cgns", "cgns;adf;hdf",
     "CGNS (HDF5/ADF): structured and unstructured zones of the first 3-D base, Vertex/CellCenter fields",
     read_cgns}};

}  // namespace

EGK_READER_PLUGIN(reader_plugin, "cgns_reader", kReaders)
