// Reader plugin: PLOT3D 3D binary xyz files (+ optional q file for the values), single- or multi-block,
// whole (plain binary) or Fortran unformatted sequential (a 4-byte byte count before and after every
// record). Endianness, float/double precision, the leading block count, IBLANK and the record markers are
// detected from the file's size and markers; a file that two layouts describe is refused with both named.
// One block without blanked points is a structured grid (egk_context_set_structured); several blocks, or
// blanked points, become one point set with tetrahedra (read_cells.hpp).
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <new>
#include <string>
#include <vector>

#include "egk/egk_plugin.h"
#include "read_cells.hpp"
#include "read_common.hpp"

namespace {

using Bytes = std::vector<unsigned char>;
using u128 = unsigned __int128;

constexpr std::uint64_t kMaxDim = std::uint64_t(1) << 30;

struct BlockDims {
  std::size_t nx = 0, ny = 0, nz = 0;
  std::size_t points() const { return nx * ny * nz; }  // < file size: checked against it when read
  bool operator!=(const BlockDims& o) const { return nx != o.nx || ny != o.ny || nz != o.nz; }
};

// What the file holds: xyz (x, y, z [+ IBLANK] per block) or q (4 reals fsmach, alpha, re, time, then the
// 5 variables per block; two records per block in a Fortran file).
enum class Content { kGrid, kSolution };

// One way of reading a file; detect() tries every combination.
struct Layout {
  bool big_endian = false;
  bool fortran = false;      // Fortran records: 4-byte byte counts around each record
  bool block_count = false;  // a leading block count (its own record in a Fortran file)
  std::size_t real_size = 4;
  bool iblank = false;
  std::vector<BlockDims> blocks;
  std::vector<std::size_t> block_data;  // byte offset of each block's first array
  std::string describe() const {
    std::string text = fortran ? "Fortran-record " : "whole ";
    text += big_endian ? "big-endian " : "little-endian ";
    text += real_size == 4 ? "float" : "double";
    if (block_count) text += ", with a block count";
    if (iblank) text += ", IBLANK";
    return text;
  }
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

// Why a layout does not describe the file, and how close it came: Fortran layouts that got past records
// rank above whole ones, whole ones whose header is plausible rank by how far their size is off.
struct Mismatch {
  int depth = 0;  // 0: header implausible; 1: a plausible header; 2 + k: k Fortran records were right
  std::uint64_t distance = std::numeric_limits<std::uint64_t>::max();
  std::string why;
  bool nearer_than(const Mismatch& o) const {
    return depth > o.depth || (depth == o.depth && distance < o.distance);
  }
};

std::string text_of(const char* format, std::uint64_t a, std::uint64_t b = 0, std::uint64_t c = 0,
                    std::uint64_t d = 0) {
  char text[200];
  std::snprintf(text, sizeof text, format, (unsigned long long)a, (unsigned long long)b,
                (unsigned long long)c, (unsigned long long)d);
  return text;
}

std::uint64_t clamp64(u128 v) {
  return v > std::numeric_limits<std::uint64_t>::max() ? std::numeric_limits<std::uint64_t>::max()
                                                       : std::uint64_t(v);
}

// Reads a file record by record: in a Fortran file each record is framed by its byte count (4 bytes,
// the file's byte order) before and after; a whole file is one stream, so a record is the next bytes.
class Records {
 public:
  Records(const Bytes& bytes, const Layout& layout) : bytes_(bytes), layout_(layout) {}
  std::size_t pos = 0;
  int framed = 0;  // Fortran records whose two markers were right

  // The next record, of exactly `size` bytes (`what` names it in the mismatch); its data starts at
  // `data`. False with the mismatch filled in if the file does not hold it or its markers lie.
  bool next(u128 size, const char* what, std::size_t& data, Mismatch& mismatch) {
    const std::size_t left = bytes_.size() - pos;
    if (!layout_.fortran) {
      if (size > left) return fail_short(size, what, mismatch);
      data = pos;
      pos += std::size_t(size);
      return true;
    }
    const std::uint64_t record = framed + 1;
    if (left < 4) return fail_short(size + 8, what, mismatch);
    const std::uint32_t leading = load_u32(bytes_.data() + pos, layout_.big_endian);
    if (leading != size) {
      mismatch.depth = framed == 0 ? 0 : 2 + framed;  // most often another precision or IBLANK: ranked last
      mismatch.distance = std::numeric_limits<std::uint64_t>::max();
      mismatch.why = text_of("Fortran record %llu (", record) + what +
                     text_of(", at byte %llu) has a leading marker of %llu bytes, not %llu", pos, leading,
                             clamp64(size));
      return false;
    }
    if (u128(leading) + 8 > left) return fail_short(size + 8, what, mismatch);
    const std::uint32_t trailing = load_u32(bytes_.data() + pos + 4 + leading, layout_.big_endian);
    if (trailing != leading) {
      mismatch.depth = 2 + framed;
      mismatch.distance = 0;
      mismatch.why = text_of("Fortran record %llu (", record) + what +
                     text_of(", at byte %llu): its leading marker says %llu bytes, its trailing marker %llu",
                             pos, leading, trailing);
      return false;
    }
    data = pos + 4;
    pos += 8 + std::size_t(leading);
    ++framed;
    return true;
  }

 private:
  bool fail_short(u128 needed, const char* what, Mismatch& mismatch) const {
    const std::size_t left = bytes_.size() - pos;
    mismatch.depth = layout_.fortran ? (framed == 0 ? 0 : 2 + framed) : 1;
    mismatch.distance = clamp64(needed - left);
    mismatch.why = std::string("the file ends inside ") + what +
                   text_of(" (%llu bytes needed at byte %llu, %llu left)", clamp64(needed), pos, left);
    return false;
  }
  const Bytes& bytes_;
  const Layout& layout_;
};

// The block count and the blocks' dims; false with the mismatch if implausible or not in the file.
bool read_header(const Bytes& bytes, Records& records, Layout& layout, Mismatch& mismatch) {
  std::uint64_t count = 1;
  std::size_t at = 0;
  if (layout.block_count) {
    if (!records.next(4, "the block count", at, mismatch)) return false;
    count = load_u32(bytes.data() + at, layout.big_endian);
    if (count == 0) {
      mismatch = Mismatch{0, mismatch.distance, "a block count of 0"};
      return false;
    }
    // Every block's dims take 12 bytes: a count the file cannot hold is refused before any allocation.
    if (12 * count > bytes.size() - records.pos) {
      mismatch.depth = layout.fortran ? 2 + records.framed : 1;
      mismatch.distance = 12 * count - (bytes.size() - records.pos);
      mismatch.why =
          text_of("a count of %llu blocks, whose dims alone take %llu bytes (%llu after the count)", count,
                  12 * count, bytes.size() - records.pos);
      return false;
    }
  }
  if (!records.next(12 * count, "the blocks' dims", at, mismatch)) return false;
  layout.blocks.resize(count);
  for (std::size_t b = 0; b < count; ++b) {
    const unsigned char* dims = bytes.data() + at + 12 * b;
    const std::uint64_t nx = load_u32(dims, layout.big_endian), ny = load_u32(dims + 4, layout.big_endian),
                        nz = load_u32(dims + 8, layout.big_endian);
    if (nx == 0 || ny == 0 || nz == 0 || nx > kMaxDim || ny > kMaxDim || nz > kMaxDim) {
      mismatch.depth = layout.fortran ? 2 + records.framed : 0;
      mismatch.distance = std::numeric_limits<std::uint64_t>::max();
      mismatch.why =
          text_of("block %llu has dims %llu x %llu x %llu (each must be in [1, 2^30])", b, nx, ny, nz);
      return false;
    }
    layout.blocks[b] = BlockDims{std::size_t(nx), std::size_t(ny), std::size_t(nz)};
  }
  return true;
}

// The blocks' arrays; records.pos ends after the last one.
bool read_blocks(Records& records, Content content, Layout& layout, Mismatch& mismatch) {
  layout.block_data.clear();
  for (std::size_t b = 0; b < layout.blocks.size(); ++b) {
    const u128 n = u128(layout.blocks[b].nx) * layout.blocks[b].ny * layout.blocks[b].nz;
    std::size_t at = 0;
    std::string what = text_of("block %llu's ", b);
    if (content == Content::kGrid) {
      what += layout.iblank ? "x, y, z and IBLANK" : "x, y, z";
      if (!records.next(3 * n * layout.real_size + (layout.iblank ? 4 * n : 0), what.c_str(), at, mismatch))
        return false;
    } else if (layout.fortran) {
      std::size_t reals = 0;  // the 4 reals' record, then the variables' (at)
      if (!records.next(4 * layout.real_size, (what + "fsmach, alpha, re, time").c_str(), reals, mismatch) ||
          !records.next(5 * n * layout.real_size, (what + "5 variables").c_str(), at, mismatch))
        return false;
    } else if (!records.next((4 + 5 * n) * layout.real_size, (what + "reals").c_str(), at, mismatch)) {
      return false;
    }
    layout.block_data.push_back(at);
  }
  return true;
}

// Whether the file is read this way: exactly, or (`loose`: whole single-block files only) with trailing
// bytes shorter than one array (VTK's Blunt Fin q file has 484 such bytes).
bool try_layout(const Bytes& bytes, Content content, bool loose, Layout& layout, Mismatch& mismatch) {
  Records records(bytes, layout);
  if (!read_header(bytes, records, layout, mismatch) || !read_blocks(records, content, layout, mismatch))
    return false;
  const std::size_t trailing = bytes.size() - records.pos;
  if (trailing == 0) return !loose;  // an exact match is found by the exact pass
  const bool ignorable = loose && !layout.fortran && layout.blocks.size() == 1 &&
                         trailing < layout.real_size * layout.blocks[0].points();
  if (ignorable) return true;
  mismatch.depth = layout.fortran ? 2 + records.framed : 1;
  mismatch.distance = trailing;
  mismatch.why = text_of("%llu bytes are left after the last block (at byte %llu)", trailing, records.pos);
  return false;
}

std::string first_ints(const Bytes& bytes) {
  if (bytes.size() < 12) return "the file is shorter than a header";
  return text_of("dims read as %llu x %llu x %llu (big endian)", load_u32(bytes.data(), true),
                 load_u32(bytes.data() + 4, true), load_u32(bytes.data() + 8, true)) +
         text_of(" or %llu x %llu x %llu (little endian)", load_u32(bytes.data(), false),
                 load_u32(bytes.data() + 4, false), load_u32(bytes.data() + 8, false));
}

// The one layout that reads the file. Exact matches first; only if there is none, whole single-block
// layouts with ignorable trailing bytes. Two matches in one pass are refused, naming both.
egk_status detect(const char* path, const Bytes& bytes, Content content, Layout& found) {
  Mismatch nearest;
  nearest.depth = -1;
  for (bool loose : {false, true}) {
    std::vector<Layout> matches;
    for (bool fortran : {false, true})
      for (bool big : {true, false})
        for (bool counted : {false, true})
          for (std::size_t real : {std::size_t(4), std::size_t(8)})
            for (bool iblank : {false, true}) {
              if (iblank && content == Content::kSolution) continue;
              if (loose && fortran) continue;
              Layout layout;
              layout.big_endian = big, layout.fortran = fortran, layout.block_count = counted;
              layout.real_size = real, layout.iblank = iblank;
              Mismatch mismatch;
              if (try_layout(bytes, content, loose, layout, mismatch))
                matches.push_back(layout);
              else if (!loose && mismatch.nearer_than(nearest))
                nearest =
                    Mismatch{mismatch.depth, mismatch.distance, layout.describe() + ": " + mismatch.why};
            }
    if (matches.size() > 1)
      return egk_plugin_error(EGK_ERROR_FORMAT,
                              "%s: %zu bytes match two PLOT3D layouts, %s (%zu blocks) and %s (%zu blocks): "
                              "refused as ambiguous",
                              path, bytes.size(), matches[0].describe().c_str(), matches[0].blocks.size(),
                              matches[1].describe().c_str(), matches[1].blocks.size());
    if (matches.size() == 1) {
      found = std::move(matches[0]);
      return EGK_OK;
    }
  }
  const std::string reason = nearest.depth > 0 ? "nearest: " + nearest.why + "; " : "";
  return egk_plugin_error(
      EGK_ERROR_FORMAT, "%s: %zu bytes match no PLOT3D 3D %s layout, whole or Fortran records (%s%s)", path,
      bytes.size(), content == Content::kGrid ? "grid" : "q", reason.c_str(), first_ints(bytes).c_str());
}

const char* const kQNames[5] = {"density", "momentum_x", "momentum_y", "momentum_z", "energy"};

int q_variable(const char* variable) {
  if (!variable || !*variable) return 0;
  for (int k = 0; k < 5; ++k)
    if (std::strcmp(variable, kQNames[k]) == 0) return k;
  if (variable[0] >= '0' && variable[0] <= '4' && variable[1] == '\0') return variable[0] - '0';
  return -1;
}

// The grid as read: coordinates as one x array, one y array, one z array over all blocks in order
// (block b's points follow block b - 1's), and whether each point is blanked (IBLANK 0).
struct Grid {
  Layout layout;
  std::vector<double> coordinates;  // 3 * points: all x, then all y, then all z
  std::vector<char> blanked;        // empty: no IBLANK 0 anywhere
  std::size_t points = 0;
};

egk_status read_grid(const char* path, Grid& grid) {
  Bytes xyz;
  egk_status status = egk_read::read_file_bytes(path, xyz);
  if (status == EGK_OK) status = detect(path, xyz, Content::kGrid, grid.layout);
  if (status != EGK_OK) return status;
  const Layout& layout = grid.layout;
  for (const BlockDims& block : layout.blocks) grid.points += block.points();  // each within the file
  const std::size_t n = grid.points;
  grid.coordinates.resize(3 * n);
  std::size_t first = 0;
  for (std::size_t b = 0; b < layout.blocks.size(); ++b) {
    const std::size_t m = layout.blocks[b].points();
    const unsigned char* data = xyz.data() + layout.block_data[b];
    for (int axis = 0; axis < 3; ++axis)
      for (std::size_t k = 0; k < m; ++k)
        grid.coordinates[axis * n + first + k] = load_real(data + (axis * m + k) * layout.real_size, layout);
    if (layout.iblank) {
      const unsigned char* iblank = data + 3 * m * layout.real_size;
      for (std::size_t k = 0; k < m; ++k)
        if (load_u32(iblank + 4 * k, layout.big_endian) == 0) {
          if (grid.blanked.empty()) grid.blanked.assign(n, 0);
          grid.blanked[first + k] = 1;
        }
    }
    first += m;
  }
  return EGK_OK;
}

std::string dims_text(const BlockDims& d) {
  return text_of("%llu x %llu x %llu", d.nx, d.ny, d.nz);
}

// One q variable of the solution file aux_path, whose blocks must be the grid's.
egk_status read_solution(const char* path, const char* aux_path, int variable, const Grid& grid,
                         std::vector<double>& values) {
  Bytes q;
  Layout solution;
  egk_status status = egk_read::read_file_bytes(aux_path, q);
  if (status == EGK_OK) status = detect(aux_path, q, Content::kSolution, solution);
  if (status != EGK_OK) return status;
  const std::vector<BlockDims>& blocks = grid.layout.blocks;
  if (solution.blocks.size() != blocks.size())
    return egk_plugin_error(EGK_ERROR_FORMAT, "%s: %zu q blocks for the %zu blocks of the grid %s", aux_path,
                            solution.blocks.size(), blocks.size(), path);
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    if (!(solution.blocks[b] != blocks[b])) continue;
    if (blocks.size() == 1)
      return egk_plugin_error(EGK_ERROR_FORMAT, "%s is %s but the grid %s is %s", aux_path,
                              dims_text(solution.blocks[0]).c_str(), path, dims_text(blocks[0]).c_str());
    return egk_plugin_error(EGK_ERROR_FORMAT, "%s: block %zu is %s but block %zu of the grid %s is %s",
                            aux_path, b, dims_text(solution.blocks[b]).c_str(), b, path,
                            dims_text(blocks[b]).c_str());
  }
  values.resize(grid.points);
  std::size_t first = 0;
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const std::size_t m = blocks[b].points();
    // A whole file's block holds the 4 reals, then the variables; block_data of a Fortran file's block is
    // its variables' record already.
    const std::size_t skip = solution.fortran ? 0 : 4;
    const unsigned char* field =
        q.data() + solution.block_data[b] + solution.real_size * (skip + variable * m);
    for (std::size_t k = 0; k < m; ++k)
      values[first + k] = load_real(field + k * solution.real_size, solution);
    first += m;
  }
  return EGK_OK;
}

// Several blocks, or blanked points: one point set with the blocks' tetrahedra. Cells with a blanked
// corner are left out, blanked points dropped, and points that a later block shares with an earlier one
// (bit for bit) kept once, with the earlier block's value.
egk_status fill_unstructured(egk_context context, const char* path, const Grid& grid,
                             const std::vector<double>& values) {
  const std::size_t n = grid.points;
  std::vector<int64_t> tets;
  std::vector<std::size_t> block_first;
  std::size_t first = 0;
  for (const BlockDims& block : grid.layout.blocks) {
    const std::size_t before = tets.size();
    egk_cells::append_structured_block(block.nx, block.ny, block.nz, int64_t(first), tets);
    if (!grid.blanked.empty()) {
      // append_structured_block writes 5 tetrahedra (20 indices) per cell, which together use all 8 of
      // its corners: a cell with a blanked corner is a group of 20 with a blanked index.
      std::size_t kept = before;
      for (std::size_t cell = before; cell < tets.size(); cell += 20) {
        bool blanked = false;
        for (std::size_t v = cell; v < cell + 20; ++v)
          blanked = blanked || grid.blanked[std::size_t(tets[v])];
        if (blanked) continue;
        std::memmove(tets.data() + kept, tets.data() + cell, 20 * sizeof(int64_t));
        kept += 20;
      }
      tets.resize(kept);
    }
    block_first.push_back(first);
    first += block.points();
  }
  // The points that stay, interleaved, and each old index's new one (-1: blanked).
  std::vector<double> points;
  std::vector<int64_t> remap(n, -1);
  std::vector<std::size_t> piece_first;
  std::size_t kept = 0;
  for (std::size_t b = 0; b < block_first.size(); ++b) {
    piece_first.push_back(kept);
    const std::size_t end = b + 1 < block_first.size() ? block_first[b + 1] : n;
    for (std::size_t p = block_first[b]; p < end; ++p) {
      if (!grid.blanked.empty() && grid.blanked[p]) continue;
      for (int axis = 0; axis < 3; ++axis) points.push_back(grid.coordinates[axis * n + p]);
      remap[p] = int64_t(kept++);
    }
  }
  if (kept == 0)
    return egk_plugin_error(EGK_ERROR_FORMAT, "%s: every point of the grid is blanked (IBLANK 0)", path);
  std::vector<int64_t> merged;
  egk_cells::merge_points_shared_between_pieces(points, piece_first, merged);
  std::vector<double> kept_values;
  if (!values.empty()) {
    kept_values.assign(points.size() / 3, 0.0);
    std::vector<char> set(kept_values.size(), 0);
    for (std::size_t p = 0; p < n; ++p)
      if (remap[p] >= 0 && !set[std::size_t(merged[std::size_t(remap[p])])]) {
        const std::size_t target = std::size_t(merged[std::size_t(remap[p])]);
        kept_values[target] = values[p], set[target] = 1;  // the first block's value
      }
  }
  for (int64_t& v : tets) v = merged[std::size_t(remap[std::size_t(v)])];
  const std::size_t no_dims[3] = {0, 0, 0};
  return egk_read::fill_context(context, points.data(), points.data() + 1, points.data() + 2,
                                points.size() / 3, 3 * sizeof(double), kept_values, no_dims, tets);
}

// Memory: each file's bytes are freed once converted. One block: 3 doubles per point from at least 12
// bytes of the xyz file and 1 double per point from at least 20 of the q file, so the doubles take at
// most twice the files' size, and peak memory (the doubles plus the context's copy of them, or plus a
// file's bytes while it is converted) stays under 4x the size of the files. Several blocks: the 5
// tetrahedra of a cell (160 bytes, held twice while the context copies them) and the interleaved points
// and merge table (about 80 bytes a point) dominate: under 40x the xyz file (measured: 35x for Blunt Fin
// as 2 float blocks, 17.5x as 2 double blocks).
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
  Grid grid;
  std::vector<double> values;
  egk_status status = read_grid(path, grid);
  if (status == EGK_OK && aux_path) status = read_solution(path, aux_path, variable, grid, values);
  if (status != EGK_OK) return status;

  if (grid.layout.blocks.size() == 1 && grid.blanked.empty()) {  // a structured grid, as it always was
    const std::size_t n = grid.points;
    const BlockDims& block = grid.layout.blocks[0];
    const std::size_t dims[3] = {block.nx, block.ny, block.nz};
    return egk_read::fill_context(context, grid.coordinates.data(), grid.coordinates.data() + n,
                                  grid.coordinates.data() + 2 * n, n, sizeof(double), values, dims, {});
  }
  return fill_unstructured(context, path, grid, values);
}

egk_status read_plot3d(egk_context context, const char* path, const egk_read_options* options) {
  return egk_read::guarded_read(read_plot3d_files, context, path, options);
}

const egk_reader_desc kReaders[] = {
    {"plot3d", "bin;xyz;x;q;p3d",
     "PLOT3D 3D binary, single or multi-block, whole or Fortran records (xyz + optional q), layout detected",
     read_plot3d}};

}  // namespace

EGK_READER_PLUGIN(reader_plugin, "plot3d", kReaders)
