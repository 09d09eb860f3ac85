// Reader plugin: PLOT3D whole, single-grid, 3D binary xyz files (+ optional q file for the values).
// Endianness, float/double precision, an optional leading grid count (= 1) and an optional IBLANK
// array are detected from the file size (trailing bytes shorter than one array are ignored); Fortran
// record markers are not supported.
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <new>
#include <string>
#include <vector>

#include "egk/egk_plugin.h"
#include "read_common.hpp"

namespace {

struct Layout {
  bool big_endian = false;
  std::size_t header_ints = 3;  // 3 dims, or 4 with a leading grid count
  std::size_t real_size = 4;
  std::size_t nx = 0, ny = 0, nz = 0;
  bool iblank = false;
};

std::uint32_t load_u32(const unsigned char* p, bool big) {
  return big ? (std::uint32_t(p[0]) << 24 | std::uint32_t(p[1]) << 16 | std::uint32_t(p[2]) << 8 | p[3])
             : (std::uint32_t(p[3]) << 24 | std::uint32_t(p[2]) << 16 | std::uint32_t(p[1]) << 8 | p[0]);
}

double load_real(const unsigned char* p, const Layout& layout) {
  unsigned char raw[8];
  const bool host_big = false;  // x86_64, aarch64: little endian
  for (std::size_t k = 0; k < layout.real_size; ++k)
    raw[k] = p[layout.big_endian != host_big ? layout.real_size - 1 - k : k];
  if (layout.real_size == 4) {
    float f;
    std::memcpy(&f, raw, 4);
    return f;
  }
  double d;
  std::memcpy(&d, raw, 8);
  return d;
}

// Candidate layouts whose dimensions are positive and whose byte count matches the file: exactly
// (first pass) or with trailing bytes shorter than one array (second pass; VTK's Blunt Fin q file has
// 484 such bytes). `arrays` real arrays of n values follow the header (3 for xyz, 5 for q), plus
// `extra_reals` reals.
bool detect(const std::vector<unsigned char>& bytes, std::size_t arrays, std::size_t extra_reals,
            bool allow_iblank, Layout& found) {
  for (bool exact : {true, false})
    for (bool big : {true, false})
      for (std::size_t header : {std::size_t(3), std::size_t(4)})
        for (std::size_t real : {std::size_t(4), std::size_t(8)})
          for (bool iblank : {false, true}) {
            if (iblank && !allow_iblank) continue;
            if (bytes.size() < 4 * header) continue;
            const unsigned char* p = bytes.data();
            if (header == 4 && load_u32(p, big) != 1) continue;
            const unsigned char* dims = p + 4 * (header - 3);
            const std::uint64_t nx = load_u32(dims, big), ny = load_u32(dims + 4, big),
                                nz = load_u32(dims + 8, big);
            if (nx == 0 || ny == 0 || nz == 0 || nx > (1u << 30) || ny > (1u << 30) || nz > (1u << 30))
              continue;
            const unsigned __int128 n = (unsigned __int128)nx * ny * nz;
            const unsigned __int128 expected =
                4 * header + real * (arrays * n + extra_reals) + (iblank ? 4 * n : 0);
            const bool fits = exact ? expected == bytes.size()
                                    : expected < bytes.size() && bytes.size() - expected < real * n;
            if (!fits) continue;
            found = Layout{big, header, real, std::size_t(nx), std::size_t(ny), std::size_t(nz), iblank};
            return true;
          }
  return false;
}

std::string dims_as_read(const std::vector<unsigned char>& bytes) {
  if (bytes.size() < 12) return "file shorter than a header";
  char text[160];
  std::snprintf(text, sizeof text, "dims read as %u x %u x %u (big endian) or %u x %u x %u (little endian)",
                load_u32(bytes.data(), true), load_u32(bytes.data() + 4, true),
                load_u32(bytes.data() + 8, true), load_u32(bytes.data(), false),
                load_u32(bytes.data() + 4, false), load_u32(bytes.data() + 8, false));
  return text;
}

const char* const kQNames[5] = {"density", "momentum_x", "momentum_y", "momentum_z", "energy"};

int q_variable(const char* variable) {
  if (!variable || !*variable) return 0;
  for (int k = 0; k < 5; ++k)
    if (std::strcmp(variable, kQNames[k]) == 0) return k;
  if (variable[0] >= '0' && variable[0] <= '4' && variable[1] == '\0') return variable[0] - '0';
  return -1;
}

// n = nx * ny * nz of a detected layout: detect() matched it against the file's size, so n and 3n (or 5n)
// reals fit in the file and no product overflows.
std::size_t point_count(const Layout& layout) {
  return layout.nx * layout.ny * layout.nz;
}

// The grid's coordinates (x block, y block, z block) from the xyz file.
egk_status read_grid(const char* path, Layout& grid, std::vector<double>& coordinates) {
  std::vector<unsigned char> xyz;
  const egk_status status = egk_read::read_file_bytes(path, xyz);
  if (status != EGK_OK) return status;
  if (!detect(xyz, 3, 0, true, grid))
    return egk_plugin_error(EGK_ERROR_FORMAT,
                            "%s: %zu bytes match no PLOT3D whole single-grid 3D layout (%s)", path,
                            xyz.size(), dims_as_read(xyz).c_str());
  const std::size_t n = point_count(grid);
  const unsigned char* data = xyz.data() + 4 * grid.header_ints;
  coordinates.resize(3 * n);
  for (std::size_t k = 0; k < 3 * n; ++k) coordinates[k] = load_real(data + k * grid.real_size, grid);
  return EGK_OK;
}

// One q variable of the solution file aux_path, which must be of the grid's dimensions.
egk_status read_solution(const char* path, const char* aux_path, int variable, const Layout& grid,
                         std::vector<double>& values) {
  std::vector<unsigned char> q;
  const egk_status status = egk_read::read_file_bytes(aux_path, q);
  if (status != EGK_OK) return status;
  Layout solution;
  if (!detect(q, 5, 4, false, solution))
    return egk_plugin_error(EGK_ERROR_FORMAT,
                            "%s: %zu bytes match no PLOT3D whole single-grid 3D q layout (%s)", aux_path,
                            q.size(), dims_as_read(q).c_str());
  if (solution.nx != grid.nx || solution.ny != grid.ny || solution.nz != grid.nz)
    return egk_plugin_error(EGK_ERROR_FORMAT, "%s is %zu x %zu x %zu but the grid %s is %zu x %zu x %zu",
                            aux_path, solution.nx, solution.ny, solution.nz, path, grid.nx, grid.ny, grid.nz);
  const std::size_t n = point_count(solution);
  const unsigned char* field = q.data() + 4 * solution.header_ints + solution.real_size * (4 + variable * n);
  values.resize(n);
  for (std::size_t k = 0; k < n; ++k) values[k] = load_real(field + k * solution.real_size, solution);
  return EGK_OK;
}

// Memory: each file's bytes are freed once converted; 3 doubles per point come from at least 12 bytes of
// the xyz file and 1 double per point from at least 20 of the q file, so the doubles take at most twice
// the files' size, and peak memory (the doubles plus the context's copy of them, or plus a file's bytes
// while it is converted) stays under 4x the size of the files.
egk_status read_plot3d_files(egk_context context, const char* path, const egk_read_options* options) {
  if (const egk_status refused = egk_read::refuse_steps_and_cell_data(path, options, "PLOT3D"))
    return refused;
  const char* aux_path = options ? options->aux_path : nullptr;
  const char* variable_name = options ? options->variable : nullptr;
  const int variable = q_variable(variable_name);
  if (aux_path && variable < 0)
    return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT,
                            "unknown PLOT3D q variable '%s' (density, momentum_x, momentum_y, momentum_z, "
                            "energy, or 0-4)",
                            variable_name);
  if (!aux_path && variable_name)
    return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT, "a q variable was named but no q file was given");
  Layout grid;
  std::vector<double> coordinates, values;
  egk_status status = read_grid(path, grid, coordinates);
  if (status == EGK_OK && aux_path) status = read_solution(path, aux_path, variable, grid, values);
  if (status != EGK_OK) return status;

  const std::size_t n = point_count(grid);
  const std::size_t dims[3] = {grid.nx, grid.ny, grid.nz};
  return egk_read::fill_context(context, coordinates.data(), coordinates.data() + n,
                                coordinates.data() + 2 * n, n, sizeof(double), values, dims, {});
}

egk_status read_plot3d(egk_context context, const char* path, const egk_read_options* options) {
  return egk_read::guarded_read(read_plot3d_files, context, path, options);
}

const egk_reader_desc kReaders[] = {
    {"plot3d", "bin;xyz;x;q;p3d",
     "PLOT3D whole single-grid 3D binary (xyz + optional q), endianness detected", read_plot3d}};

}  // namespace

EGK_READER_PLUGIN(reader_plugin, "plot3d", kReaders)
