/* Reader bad inputs E70-E89 (docs/errors.md), included by tests/test_errors.c after its helpers: inputs
 * that are not regular files (each must be refused at once: an alarm ends the test if a read blocks),
 * counts a file declares but does not hold (refused without allocating for them: measured), strict
 * integer counts, cell indices named with their cell, and file bytes quoted printable and cut short. */
#include <errno.h>
#include <fcntl.h>
#include <malloc.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>

/* The last recorded message holds no raw file bytes: printable ASCII only, and short. */
static void assert_last_message_printable(void) {
  assert_true(outcome_count > 0);
  const char* message = outcomes[outcome_count - 1].message;
  assert_true(strlen(message) < strlen(tmp_dir) + 256); /* a 4 KiB token would be 4 KiB */
  for (const char* c = message; *c; ++c) assert_true(*c >= 0x20 && *c < 0x7f);
}

/* A field of /proc/self/status in KiB ("VmRSS", "VmHWM"), -1 if unknown. */
static long proc_status_kib(const char* name) {
  FILE* file = fopen("/proc/self/status", "r");
  if (!file) return -1;
  char line[256];
  long value = -1;
  while (fgets(line, sizeof line, file))
    if (strncmp(line, name, strlen(name)) == 0 && line[strlen(name)] == ':')
      value = atol(line + strlen(name) + 1);
  fclose(file);
  return value;
}

/* Peak resident memory of reading path, in KiB above the resident memory before: measured in a child
 * process that first returns its free heap to the system and resets its peak (/proc/self/clear_refs), so
 * that neither can hide the reader's memory. -1 if the child failed. */
static long reader_memory_growth_kib(const char* path, const char* format) {
  int channel[2];
  assert_int_equal(pipe(channel), 0);
  const pid_t child = fork();
  assert_true(child >= 0);
  if (child == 0) {
    close(channel[0]);
    malloc_trim(0); /* free heap pages would otherwise be reused unseen */
    FILE* reset = fopen("/proc/self/clear_refs", "w");
    const int peak_reset = reset && fputs("5", reset) >= 0 && fclose(reset) == 0;
    const long before = proc_status_kib("VmRSS");
    egk_context context = NULL;
    egk_read_options options;
    egk_read_options_default(&options);
    options.format = format;
    if (egk_context_create(&context) == EGK_OK) egk_read_file(context, path, &options);
    const long growth = peak_reset && before >= 0 ? proc_status_kib("VmHWM") - before : -1;
    _exit(write(channel[1], &growth, sizeof growth) == (ssize_t)sizeof growth ? 0 : 1);
  }
  close(channel[1]);
  long growth = -1;
  if (read(channel[0], &growth, sizeof growth) != (ssize_t)sizeof growth) growth = -1;
  close(channel[0]);
  int status = 0;
  assert_int_equal(waitpid(child, &status, 0), child);
  return WIFEXITED(status) && WEXITSTATUS(status) == 0 ? growth : -1;
}

/* A VTK file of `size` bytes whose POINTS declares about size / 3 points but holds one; the rest is
 * padding (ASCII: spaces; BINARY: 12 bytes of one point, then too few bytes for the others). */
static void write_vtk_declaring_more_than_held(const char* path, size_t size, int binary) {
  char header[256];
  snprintf(header, sizeof header, "# vtk DataFile Version 3.0\nt\n%s\nDATASET POLYDATA\nPOINTS %zu float\n%s",
           binary ? "BINARY" : "ASCII", (size - 200) / 3, binary ? "" : "0 0 0\n");
  unsigned char* bytes = malloc(size);
  assert_non_null(bytes);
  memset(bytes, binary ? 0 : ' ', size);
  memcpy(bytes, header, strlen(header));
  write_bytes(path, bytes, size);
  free(bytes);
}

/* The reader refuses the file and its memory grows by less than twice the file's size (the file's bytes
 * are read once; the old reader allocated 8 bytes per declared value first: ~9x). */
static void expect_refused_within_memory(const char* id, const char* path, size_t size) {
  expect_read_refused(id, path, "vtk", NULL);
  if (test_under_valgrind()) return; /* valgrind's own memory hides the reader's */
  const long growth = reader_memory_growth_kib(path, "vtk");
  print_message("%s: reading a %zu KiB file grew the peak memory by %ld KiB\n", id, size >> 10, growth);
  assert_true(growth >= 0);
  assert_true((size_t)growth * 1024 < 2 * size);
}

static const char* const kVtkTetraHeader =
    "# vtk DataFile Version 4.2\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n0 0 0 1 0 0 0 1 0 0 0 "
    "1\n";

static void write_vtk_cells(const char* name, const char* header, const char* cells) {
  char text[1024];
  snprintf(text, sizeof text, "%s%s", header, cells);
  write_text(tmp_path(name), text);
}

static void test_reader_bad_inputs(void** state) {
  (void)state;
  alarm(120); /* a read that blocks (a FIFO, a device) ends the test here instead of hanging it */

  /* Not regular files: refused before a byte is read. */
  char fifo[600]; /* kept: tmp_path's buffers are reused */
  snprintf(fifo, sizeof fifo, "%s", tmp_path("fifo.csv"));
  unlink(fifo);
  assert_int_equal(mkfifo(fifo, 0600), 0);
  expect_read_refused("E70", fifo, "csv", NULL);
  expect_read_refused("E71", "/dev/zero", "vtk", NULL);

  unsigned char grid[12 + 96];
  plot3d_header(grid, 2, 2, 2, 0);
  for (int i = 0; i < 24; ++i) {
    const float f = (float)((i % 8) >> (i / 8) & 1);
    memcpy(grid + 12 + 4 * i, &f, 4);
  }
  char xyz[600];
  snprintf(xyz, sizeof xyz, "%s", tmp_path("reader_grid.xyz"));
  write_bytes(xyz, grid, sizeof grid);
  const char* folder = tmp_path("folder.q");
  assert_true(mkdir(folder, 0700) == 0 || errno == EEXIST);
  expect_read_refused("E72", xyz, "plot3d", folder);
  expect_read_refused("E73", xyz, "plot3d", fifo);
  unlink(fifo);

  /* A Unix socket, bound by a relative name (socket paths are limited to 108 bytes). */
  const int cwd = open(".", O_RDONLY | O_DIRECTORY);
  assert_true(cwd >= 0);
  assert_int_equal(chdir(tmp_dir), 0);
  const int sock = socket(AF_UNIX, SOCK_STREAM, 0);
  assert_true(sock >= 0);
  struct sockaddr_un address;
  memset(&address, 0, sizeof address);
  address.sun_family = AF_UNIX;
  snprintf(address.sun_path, sizeof address.sun_path, "reader.sock");
  unlink(address.sun_path);
  assert_int_equal(bind(sock, (struct sockaddr*)&address, sizeof address), 0);
  expect_read_refused("E74", "reader.sock", "csv", NULL);
  close(sock);
  unlink("reader.sock");
  assert_int_equal(fchdir(cwd), 0);
  close(cwd);

  /* Declared more than held: refused without allocating for the declared count. */
  const size_t size = (size_t)8 << 20;
  write_vtk_declaring_more_than_held(tmp_path("declares_ascii.vtk"), size, 0);
  expect_refused_within_memory("E75", tmp_path("declares_ascii.vtk"), size);
  write_vtk_declaring_more_than_held(tmp_path("declares_binary.vtk"), size, 1);
  expect_refused_within_memory("E76", tmp_path("declares_binary.vtk"), size);

  /* Cell indices and types: the message names the cell and the index. */
  write_vtk_cells("cells_index.vtk", kVtkTetraHeader,
                  "CELLS 2 10\n4 0 1 2 3\n4 0 1 2 12\nCELL_TYPES 2\n10\n10\n");
  expect_read_refused("E77", tmp_path("cells_index.vtk"), "vtk", NULL);
  const char* header51 =
      "# vtk DataFile Version 5.1\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n0 0 0 1 0 0 0 1 0 0 "
      "0 1\n";
  write_vtk_cells("connectivity_index.vtk", header51,
                  "CELLS 3 8\nOFFSETS vtktypeint64\n0 4 8\nCONNECTIVITY vtktypeint64\n0 1 2 3 0 1 2 9\n"
                  "CELL_TYPES 2\n10\n10\n");
  expect_read_refused("E78", tmp_path("connectivity_index.vtk"), "vtk", NULL);
  write_vtk_cells("offsets_decrease.vtk", header51,
                  "CELLS 4 8\nOFFSETS vtktypeint64\n0 4 2 8\nCONNECTIVITY vtktypeint64\n0 1 2 3 0 1 2 3\n"
                  "CELL_TYPES 3\n10\n10\n10\n");
  expect_read_refused("E79", tmp_path("offsets_decrease.vtk"), "vtk", NULL);
  write_vtk_cells("cell_type.vtk", kVtkTetraHeader, "CELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n300\n");
  expect_read_refused("E80", tmp_path("cell_type.vtk"), "vtk", NULL);

  /* File bytes in messages: printable, cut to 32 bytes. */
  const char* keyword =
      "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 1 float\n0 0 0\nSP\x01\xffLINES 3\n";
  write_text(tmp_path("binary_keyword.vtk"), keyword);
  expect_read_refused("E81", tmp_path("binary_keyword.vtk"), "vtk", NULL);
  assert_last_message_printable();
  unsigned char blob[4096];
  const char* start = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 1 float\n0 0 0\n";
  memcpy(blob, start, strlen(start));
  memset(blob + strlen(start), 0xC3, sizeof blob - strlen(start));
  write_bytes(tmp_path("binary_blob.vtk"), blob, sizeof blob);
  expect_read_refused("E82", tmp_path("binary_blob.vtk"), "vtk", NULL);
  assert_last_message_printable();

  static const char field[] = "x,y,z\n0,0,0\n1,1\0\xff,2\n"; /* "1\0..." was read as 1 */
  write_bytes(tmp_path("binary_field.csv"), field, sizeof field - 1);
  expect_read_refused("E83", tmp_path("binary_field.csv"), "csv", NULL);
  assert_last_message_printable();
  static const char utf16[] = "\xff\xfex\0,\0y\0,\0z\0\n\0";
  write_bytes(tmp_path("utf16.csv"), utf16, sizeof utf16 - 1);
  expect_read_refused("E84", tmp_path("utf16.csv"), "csv", NULL);
  assert_last_message_printable();

  /* CR-only line endings: the line numbers stay right. */
  write_text(tmp_path("cr_only.csv"), "x,y,z\r0,0,0\r\r1,0,zero\r");
  expect_read_refused("E85", tmp_path("cr_only.csv"), "csv", NULL);

  /* Counts: whole decimal integers within int64; a product of counts beyond the file. */
  const char* points = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS %s float\n0 0 0\n";
  const char* const counts[3] = {"99999999999999999999", "1e30", "0x10"};
  for (int k = 0; k < 3; ++k) {
    char text[256], id[8], name[32];
    snprintf(text, sizeof text, points, counts[k]);
    snprintf(name, sizeof name, "count_%d.vtk", k);
    write_text(tmp_path(name), text);
    snprintf(id, sizeof id, "E%d", 86 + k);
    expect_read_refused(id, tmp_path(name), "vtk", NULL);
  }
  write_text(tmp_path("field_product.vtk"),
             "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 1 float\n0 0 0\nPOINT_DATA 1\n"
             "FIELD f 1\na 90 90 float\n1\n");
  expect_read_refused("E89", tmp_path("field_product.vtk"), "vtk", NULL);
  alarm(0);
}

/* Multi-block and Fortran-record PLOT3D, VTK higher-order cells and cell data: E240-E259. */

/* Little-endian PLOT3D pieces: ints, and float arrays of a 2x2x2 block (x, y, z of a unit cube). */
static size_t put_le32(unsigned char* out, uint32_t value) {
  for (int b = 0; b < 4; ++b) out[b] = (unsigned char)(value >> (8 * b));
  return 4;
}

static size_t put_cube_xyz(unsigned char* out) {
  for (int i = 0; i < 24; ++i) {
    const float f = (float)((i % 8) >> (i / 8) & 1);
    memcpy(out + 4 * i, &f, 4);
  }
  return 96;
}

/* A 2-block whole grid of two 2x2x2 cubes (count, dims, arrays). */
static size_t two_block_grid(unsigned char* out) {
  size_t at = put_le32(out, 2);
  for (int d = 0; d < 6; ++d) at += put_le32(out + at, 2);
  at += put_cube_xyz(out + at);
  return at + put_cube_xyz(out + at);
}

static void test_reader_multiblock_and_cell_data(void** state) {
  (void)state;
  unsigned char bytes[1024] = {0};

  /* a block count beyond the file */
  size_t at = put_le32(bytes, 1000000);
  for (int d = 0; d < 3; ++d) at += put_le32(bytes + at, 2);
  at += put_cube_xyz(bytes + at);
  write_bytes(tmp_path("count_beyond.xyz"), bytes, at);
  expect_read_refused("E240", tmp_path("count_beyond.xyz"), "plot3d", NULL);

  /* a Fortran record whose trailing marker lies: record 3 (the coordinates) */
  at = put_le32(bytes, 4), at += put_le32(bytes + at, 1), at += put_le32(bytes + at, 4);
  at += put_le32(bytes + at, 12);
  for (int d = 0; d < 3; ++d) at += put_le32(bytes + at, 2);
  at += put_le32(bytes + at, 12);
  at += put_le32(bytes + at, 96);
  at += put_cube_xyz(bytes + at);
  at += put_le32(bytes + at, 100);
  write_bytes(tmp_path("marker_lies.xyz"), bytes, at);
  expect_read_refused("E241", tmp_path("marker_lies.xyz"), "plot3d", NULL);
  write_bytes(tmp_path("record_cut.xyz"), bytes, at - 40); /* the file ends inside the coordinates */
  expect_read_refused("E242", tmp_path("record_cut.xyz"), "plot3d", NULL);

  /* q files that do not match a 2-block grid: 1 block; 2 blocks, the second 2x2x3 */
  char grid[600];
  snprintf(grid, sizeof grid, "%s", tmp_path("two_blocks.xyz"));
  write_bytes(grid, bytes, two_block_grid(bytes));
  unsigned char q[1024] = {0};
  at = put_le32(q, 1);
  for (int d = 0; d < 3; ++d) at += put_le32(q + at, 2);
  at += 4 * (4 + 5 * 8);
  write_bytes(tmp_path("one_block.q"), q, at);
  expect_read_refused("E243", grid, "plot3d", tmp_path("one_block.q"));
  at = put_le32(q, 2);
  const uint32_t dims[6] = {2, 2, 2, 2, 2, 3};
  for (int d = 0; d < 6; ++d) at += put_le32(q + at, dims[d]);
  at += 4 * (4 + 5 * 8) + 4 * (4 + 5 * 12);
  write_bytes(tmp_path("other_block.q"), q, at);
  expect_read_refused("E244", grid, "plot3d", tmp_path("other_block.q"));

  /* 28 bytes that two layouts read: ints 1 1 1 1 = one 1x1x1 block with IBLANK, or a count of 1 */
  at = 0;
  for (int d = 0; d < 7; ++d) at += put_le32(bytes + at, 1);
  write_bytes(tmp_path("ambiguous.xyz"), bytes, at);
  expect_read_refused("E245", tmp_path("ambiguous.xyz"), "plot3d", NULL);

  /* IBLANK 0 everywhere */
  at = 0;
  for (int d = 0; d < 3; ++d) at += put_le32(bytes + at, 2);
  at += put_cube_xyz(bytes + at);
  for (int p = 0; p < 8; ++p) at += put_le32(bytes + at, 0);
  write_bytes(tmp_path("all_blanked.xyz"), bytes, at);
  expect_read_refused("E253", tmp_path("all_blanked.xyz"), "plot3d", NULL);

  /* VTK: higher-order cells with too few nodes */
  write_vtk_cells("quadratic_short.vtk", kVtkTetraHeader, "CELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n24\n");
  expect_read_refused("E246", tmp_path("quadratic_short.vtk"), "vtk", NULL);
  write_vtk_cells("hexahedron_short.vtk", kVtkTetraHeader, "CELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n12\n");
  expect_read_refused("E247", tmp_path("hexahedron_short.vtk"), "vtk", NULL);

  /* VTK cell data */
  write_vtk_cells("cell_count.vtk", kVtkTetraHeader,
                  "CELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\nCELL_DATA 3\nSCALARS p float\nLOOKUP_TABLE default\n"
                  "1 2 3\n");
  expect_read_refused("E248", tmp_path("cell_count.vtk"), "vtk", NULL);
  write_vtk_cells("point_field.vtk", kVtkTetraHeader,
                  "CELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\nPOINT_DATA 4\nSCALARS t float\nLOOKUP_TABLE default\n"
                  "1 2 3 4\n");
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  egk_read_options options;
  CHECK_OK(egk_read_options_default_v2(&options));
  options.cell_data = EGK_CELL_DATA_CENTERS;
  record("E249", egk_read_file(context, tmp_path("point_field.vtk"), &options));
  options.variable = "nonesuch";
  options.cell_data = EGK_CELL_DATA_AVERAGE;
  record("E250", egk_read_file(context, tmp_path("point_field.vtk"), &options));
  size_t points = 99;
  CHECK_OK(egk_context_get_info(context, &points, NULL, NULL));
  assert_int_equal(points, 0);
  egk_context_release(context);
  write_text(tmp_path("polydata_cells.vtk"),
             "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\n"
             "POLYGONS 1 4\n3 0 1 2\nCELL_DATA 1\nSCALARS p float\nLOOKUP_TABLE default\n5\n");
  expect_read_refused("E251", tmp_path("polydata_cells.vtk"), "vtk", NULL);
  write_vtk_cells("no_cell_points.vtk", kVtkTetraHeader,
                  "CELLS 1 1\n0\nCELL_TYPES 1\n1\nCELL_DATA 1\nSCALARS p float\nLOOKUP_TABLE default\n5\n");
  expect_read_refused("E252", tmp_path("no_cell_points.vtk"), "vtk", NULL);
}
