/* Reader bad inputs E70-E89 and VTK XML's E200-E214 (docs/errors.md), included by tests/test_errors.c after
 * its helpers: inputs that are not regular files (each must be refused at once: an alarm ends the test if a
 * read blocks), counts a file declares but does not hold (refused without allocating for them: measured),
 * strict integer counts, cell indices named with their cell, and file bytes quoted printable and cut short.
 */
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

/* ---- VTK XML (the vtk_xml reader): E200-E214 ---------------------------------------------------------- */

/* A .vtu of one tetrahedron: VTKFile attributes `file`, NumberOfPoints `count` (4 if NULL), the Points
 * DataArray's attributes `points` and its text, cells given as ASCII connectivity / offsets / types, then
 * `tail` (e.g. an AppendedData element). */
static void write_vtu(const char* name, const char* file, const char* count, const char* points,
                      const char* points_text, const char* connectivity, const char* offsets,
                      const char* types, const char* tail) {
  char text[4096];
  snprintf(
      text, sizeof text,
      "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" "
      "byte_order=\"LittleEndian\" %s>\n<UnstructuredGrid><Piece NumberOfPoints=\"%s\" NumberOfCells=\"1\">\n"
      "<Points><DataArray type=\"Float32\" NumberOfComponents=\"3\" %s>%s</DataArray></Points>\n<Cells>\n"
      "<DataArray type=\"Int32\" Name=\"connectivity\" format=\"ascii\">%s</DataArray>\n"
      "<DataArray type=\"Int32\" Name=\"offsets\" format=\"ascii\">%s</DataArray>\n"
      "<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">%s</DataArray>\n"
      "</Cells></Piece></UnstructuredGrid>\n%s</VTKFile>\n",
      file, count ? count : "4", points, points_text, connectivity, offsets, types, tail);
  write_text(tmp_path(name), text);
}

static const char* const kTetraPoints = "0 0 0 1 0 0 0 1 0 0 0 1";

/* A .vtu whose Points are appended raw: `appended` bytes (header words and data) after the `_`. */
static void write_vtu_appended(const char* name, const char* file, const unsigned char* appended,
                               size_t size) {
  char head[4096];
  snprintf(
      head, sizeof head,
      "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" %s>\n<UnstructuredGrid>"
      "<Piece NumberOfPoints=\"4\" NumberOfCells=\"0\">\n<Points><DataArray type=\"Float32\" "
      "NumberOfComponents=\"3\" format=\"appended\" offset=\"0\"/></Points>\n</Piece></UnstructuredGrid>\n"
      "<AppendedData encoding=\"raw\">\n_",
      file);
  static const char tail[] = "\n</AppendedData>\n</VTKFile>\n";
  const size_t total = strlen(head) + size + strlen(tail);
  unsigned char* bytes = malloc(total);
  assert_non_null(bytes);
  memcpy(bytes, head, strlen(head));
  memcpy(bytes + strlen(head), appended, size);
  memcpy(bytes + strlen(head) + size, tail, strlen(tail));
  write_bytes(tmp_path(name), bytes, total);
  free(bytes);
}

static void put_u32(unsigned char* p, uint32_t word) {
  for (int k = 0; k < 4; ++k) p[k] = (unsigned char)(word >> (8 * k));
}

static void vtk_xml_bad_inputs(void) {
  /* Declared sizes beyond the file: an 8 MiB file whose appended header declares 4 GiB of points is refused
   * without allocating for them. */
  const size_t size = (size_t)8 << 20;
  unsigned char* appended = calloc(size, 1);
  assert_non_null(appended);
  put_u32(appended, 0xFFFFFFF0u);
  write_vtu_appended("declares.vtu", "header_type=\"UInt32\"", appended, size);
  free(appended);
  expect_read_refused("E200", tmp_path("declares.vtu"), "vtk_xml", NULL);
  if (!test_under_valgrind()) {
    const long growth = reader_memory_growth_kib(tmp_path("declares.vtu"), "vtk_xml");
    print_message("E200: reading an 8 MiB .vtu grew the peak memory by %ld KiB\n", growth);
    assert_true(growth >= 0);
    assert_true((size_t)growth * 1024 < 2 * size);
  }
  write_vtu("declares_ascii.vtu", "", "1000000000000", "format=\"ascii\"", kTetraPoints, "0 1 2 3", "4", "10",
            "");
  expect_read_refused("E201", tmp_path("declares_ascii.vtu"), "vtk_xml", NULL);

  /* Bad base64. */
  write_vtu("base64.vtu", "", NULL, "format=\"binary\"", "MAAAAA*AAAAAAAAA", "0 1 2 3", "4", "10", "");
  expect_read_refused("E202", tmp_path("base64.vtu"), "vtk_xml", NULL);

  /* zlib block sizes that lie: beyond deflate's ratio, and smaller than the data. */
  unsigned char lie[16 + 10] = {0};
  put_u32(lie, 1), put_u32(lie + 4, 1000000), put_u32(lie + 8, 0), put_u32(lie + 12, 10);
  write_vtu_appended("zlib_ratio.vtu", "compressor=\"vtkZLibDataCompressor\"", lie, sizeof lie);
  expect_read_refused("E203", tmp_path("zlib_ratio.vtu"), "vtk_xml", NULL);
  static const unsigned char zeros48[] = {0x78, 0x9c, 0x63, 0x60, 0x20, 0x0d,
                                          0x00, 0x00, 0x00, 0x30, 0x00, 0x01}; /* zlib of 48 zero bytes */
  unsigned char short_block[16 + sizeof zeros48];
  put_u32(short_block, 1), put_u32(short_block + 4, 16), put_u32(short_block + 8, 0);
  put_u32(short_block + 12, sizeof zeros48);
  memcpy(short_block + 16, zeros48, sizeof zeros48);
  write_vtu_appended("zlib_short.vtu", "compressor=\"vtkZLibDataCompressor\"", short_block,
                     sizeof short_block);
  expect_read_refused("E204", tmp_path("zlib_short.vtu"), "vtk_xml", NULL);

  /* A piece file missing. */
  write_text(tmp_path("missing_piece.pvtu"),
             "<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\"><PUnstructuredGrid GhostLevel=\"0\">"
             "<PPoints><PDataArray type=\"Float32\" NumberOfComponents=\"3\"/></PPoints>"
             "<Piece Source=\"no_such_piece.vtu\"/></PUnstructuredGrid></VTKFile>\n");
  expect_read_refused("E205", tmp_path("missing_piece.pvtu"), "vtk_xml", NULL);

  /* An offset past the appended data. */
  write_vtu("offset.vtu", "", NULL, "format=\"appended\" offset=\"5000\"", "", "0 1 2 3", "4", "10",
            "<AppendedData encoding=\"raw\">\n_0123456789\n</AppendedData>\n");
  expect_read_refused("E206", tmp_path("offset.vtu"), "vtk_xml", NULL);

  /* Cells: a point index outside the points, a tetrahedron of 3 points. */
  write_vtu("cell_index.vtu", "", NULL, "format=\"ascii\"", kTetraPoints, "0 1 2 9", "4", "10", "");
  expect_read_refused("E207", tmp_path("cell_index.vtu"), "vtk_xml", NULL);
  write_vtu("cell_size.vtu", "", NULL, "format=\"ascii\"", kTetraPoints, "0 1 2", "3", "10", "");
  expect_read_refused("E208", tmp_path("cell_size.vtu"), "vtk_xml", NULL);

  /* XML: not well-formed; a DOCTYPE with entities (never expanded); an unknown compressor and VTKFile type.
   */
  write_text(tmp_path("mismatched.vtu"),
             "<VTKFile type=\"UnstructuredGrid\">\n<UnstructuredGrid>\n</VTKFile>\n");
  expect_read_refused("E209", tmp_path("mismatched.vtu"), "vtk_xml", NULL);
  write_text(
      tmp_path("entities.vtu"),
      "<?xml version=\"1.0\"?>\n<!DOCTYPE VTKFile [<!ENTITY a \"aaaaaaaaaa\"><!ENTITY b \"&a;&a;&a;&a;\">]>\n"
      "<VTKFile type=\"UnstructuredGrid\">&b;</VTKFile>\n");
  expect_read_refused("E210", tmp_path("entities.vtu"), "vtk_xml", NULL);
  write_vtu("compressor.vtu", "compressor=\"vtkZstdDataCompressor\"", NULL, "format=\"ascii\"", kTetraPoints,
            "0 1 2 3", "4", "10", "");
  expect_read_refused("E211", tmp_path("compressor.vtu"), "vtk_xml", NULL);
  write_text(tmp_path("polydata.vtp"), "<VTKFile type=\"PolyData\"><PolyData/></VTKFile>\n");
  expect_read_refused("E212", tmp_path("polydata.vtp"), "vtk_xml", NULL);

  /* A corrupt LZ4 block. */
  unsigned char lz4[16 + 8];
  put_u32(lz4, 1), put_u32(lz4 + 4, 48), put_u32(lz4 + 8, 0), put_u32(lz4 + 12, 8);
  memset(lz4 + 16, 0xFF, 8);
  write_vtu_appended("lz4.vtu", "compressor=\"vtkLZ4DataCompressor\"", lz4, sizeof lz4);
  expect_read_refused("E213", tmp_path("lz4.vtu"), "vtk_xml", NULL);

  /* An image whose extent makes far more points than the file describes. */
  write_text(tmp_path("extent.vti"),
             "<VTKFile type=\"ImageData\"><ImageData WholeExtent=\"0 999 0 999 0 999\" Origin=\"0 0 0\" "
             "Spacing=\"1 1 1\"><Piece Extent=\"0 999 0 999 0 999\"/></ImageData></VTKFile>\n");
  expect_read_refused("E214", tmp_path("extent.vti"), "vtk_xml", NULL);
}

/* The seed file tests/fuzz/corpus/NAME (written by the library's own writer), its first `keep` bytes (all
 * if 0) written to tmp_path(out). */
static void write_corpus_prefix(const char* name, size_t keep, const char* out) {
  char relative[256];
  snprintf(relative, sizeof relative, "tests/fuzz/corpus/%s", name);
  FILE* file = fopen(source_path(relative), "rb");
  assert_non_null(file);
  static unsigned char bytes[1 << 16];
  const size_t size = fread(bytes, 1, sizeof bytes, file);
  fclose(file);
  assert_true(size > 0 && size < sizeof bytes);
  write_bytes(tmp_path(out), bytes, keep && keep < size ? keep : size);
}

/* E220-E229: the CGNS and Exodus II readers (the library runs in a child process). */
static void library_reader_bad_inputs(void) {
  write_text(tmp_path("text.cgns"), "CGNS? no: plain text\n");
  expect_read_refused("E220", tmp_path("text.cgns"), "cgns", NULL);
  write_corpus_prefix("cgns/two_zones.cgns", 9000, "half.cgns");
  expect_read_refused("E221", tmp_path("half.cgns"), "cgns", NULL);
  write_corpus_prefix("cgns/two_zones.cgns", 0, "zones.cgns");
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  egk_read_options options;
  CHECK_OK(egk_read_options_default_v2(&options));
  options.format = "cgns";
  options.step = 3;
  record("E222", egk_read_file(context, tmp_path("zones.cgns"), &options));
  options.step = 0;
  options.variable = "Velocity";
  record("E223", egk_read_file(context, tmp_path("zones.cgns"), &options));
  write_text(tmp_path("text.exo"), "not netCDF\n");
  expect_read_refused("E224", tmp_path("text.exo"), "exodus", NULL);
  write_corpus_prefix("exodus/hex_two_steps.exo", 2000, "half.exo");
  expect_read_refused("E225", tmp_path("half.exo"), "exodus", NULL);
  write_corpus_prefix("exodus/hex_two_steps.exo", 0, "hex.exo");
  options.format = "exodus";
  options.variable = NULL;
  options.step = 5;
  record("E226", egk_read_file(context, tmp_path("hex.exo"), &options));
  options.step = 0;
  options.variable = "temp";
  options.cell_data = EGK_CELL_DATA_CENTERS;
  record("E227", egk_read_file(context, tmp_path("hex.exo"), &options));
  size_t points = 9;
  int values = 9, cells = 9;
  CHECK_OK(egk_context_get_info(context, &points, &values, &cells));
  assert_int_equal(points, 0);
  egk_context_release(context);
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
  vtk_xml_bad_inputs();
  library_reader_bad_inputs();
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
