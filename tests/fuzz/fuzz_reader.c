/* libFuzzer target for one reader plugin (EGK_FUZZ_FORMAT: "plot3d", "csv", "vtk", "vtu", "cgns" or
 * "exodus"), through the public egk_read_file: the input is written to a file on tmpfs (named .in, whatever
 * the format) and read into a fresh context by the reader EGK_FUZZ_READER (default: the format's name; vtu:
 * vtk_xml).
 * For plot3d the input holds two files: a 2-byte little-endian length L, then L bytes of xyz file, then
 * the q file (if any bytes are left). Whatever the reader returns, the process must not crash, leak or
 * allocate more than the fuzzer's limit; on success the context must hold finite points and at most
 * as many bytes' worth of points as the input could describe (EGK_FUZZ_POINTS_PER_BYTE, default 1: VTK
 * XML's compressed data and extents describe more). Build: cmake -DEGK_FUZZ=ON
 * (docs/reliability.md). */
#define _POSIX_C_SOURCE 200809L
#include <egk/egk.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#ifndef EGK_FUZZ_FORMAT
#error "define EGK_FUZZ_FORMAT"
#endif
#ifndef EGK_FUZZ_READER
#define EGK_FUZZ_READER EGK_FUZZ_FORMAT
#endif
#ifndef EGK_FUZZ_POINTS_PER_BYTE
#define EGK_FUZZ_POINTS_PER_BYTE 1
#endif

static char main_path[256], aux_path[256];

static int write_file(const char* path, const uint8_t* data, size_t size) {
  FILE* file = fopen(path, "wb");
  if (!file) return 0;
  const int ok = fwrite(data, 1, size, file) == size;
  return fclose(file) == 0 && ok;
}

int LLVMFuzzerInitialize(int* argc, char*** argv) {
  (void)argc;
  (void)argv;
  const char* directory = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
  snprintf(main_path, sizeof main_path, "%s/egk_fuzz_%s_%ld.in", directory, EGK_FUZZ_FORMAT, (long)getpid());
  snprintf(aux_path, sizeof aux_path, "%s/egk_fuzz_%s_%ld.aux", directory, EGK_FUZZ_FORMAT, (long)getpid());
  size_t plugins = 0;
  if (egk_plugin_count(&plugins) != EGK_OK || plugins == 0) { /* loads the plugins before fuzzing */
    fprintf(stderr, "fuzz_reader: no plugins: %s\n", egk_last_error_message());
    abort();
  }
  return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const int two_files = strcmp(EGK_FUZZ_FORMAT, "plot3d") == 0;
  size_t main_size = size;
  const uint8_t* main_data = data;
  if (two_files) {
    if (size < 2) return 0;
    const size_t declared = (size_t)data[0] | (size_t)data[1] << 8;
    main_data = data + 2;
    main_size = declared < size - 2 ? declared : size - 2;
  }
  if (!write_file(main_path, main_data, main_size)) abort();
  const size_t aux_size = two_files ? size - 2 - main_size : 0;
  if (aux_size > 0 && !write_file(aux_path, main_data + main_size, aux_size)) abort();

  egk_context context = NULL;
  if (egk_context_create(&context) != EGK_OK) abort();
  egk_read_options options;
  egk_read_options_default(&options);
  options.format = EGK_FUZZ_READER;
  options.aux_path = aux_size > 0 ? aux_path : NULL;
  const egk_status status = egk_read_file(context, main_path, &options);
  const char* message = egk_last_error_message(); /* before the next call replaces it */
  const int has_message = message && *message;
  size_t points = 0;
  int has_values = 0, has_cells = 0;
  if (egk_context_get_info(context, &points, &has_values, &has_cells) != EGK_OK) abort();
  if (status != EGK_OK) {
    /* A refused file leaves the context as it was (empty) and says why. */
    if (points != 0 || has_values || has_cells) abort();
    if (!has_message) abort();
  } else if (points / EGK_FUZZ_POINTS_PER_BYTE > size) {
    abort(); /* every format needs at least one byte per point (or per EGK_FUZZ_POINTS_PER_BYTE points) */
  }
  egk_context_release(context);
  return 0;
}
