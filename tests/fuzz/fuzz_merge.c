/* libFuzzer target for egk merge's VDB reading (the vdb exporter's merge, through the public
 * egk_merge_files): the input holds one or two .vdb files, a 2-byte little-endian length L, then L bytes
 * of the first file, then the second (if any bytes are left). They are written to a fresh folder on tmpfs
 * and merged into an output file in its own folder (all removed at exit). A refused merge must say why and
 * leave that folder empty (no output, no temporary file); an accepted one must leave exactly the output,
 * which egk must read back (merging it alone succeeds). Build: cmake -DEGK_FUZZ=ON (docs/reliability.md). */
#define _POSIX_C_SOURCE 200809L
#include <dirent.h>
#include <egk/egk.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static char root_dir[200], input_path[2][256], out_dir[256], out_path[300], again_path[300];

static int write_file(const char* path, const uint8_t* data, size_t size) {
  FILE* file = fopen(path, "wb");
  if (!file) return 0;
  const int ok = fwrite(data, 1, size, file) == size;
  return fclose(file) == 0 && ok;
}

/* Entries of out_dir; each is removed when clean is set. */
static int entries_of_out_dir(int clean) {
  DIR* dir = opendir(out_dir);
  if (!dir) abort();
  int entries = 0;
  for (struct dirent* entry; (entry = readdir(dir));) {
    if (strcmp(entry->d_name, ".") == 0 || strcmp(entry->d_name, "..") == 0) continue;
    ++entries;
    if (clean) {
      char path[600];
      snprintf(path, sizeof path, "%s/%s", out_dir, entry->d_name);
      unlink(path);
    }
  }
  closedir(dir);
  return entries;
}

/* Removes the folder and its files at exit. */
static void remove_work_folder(void) {
  entries_of_out_dir(1);
  rmdir(out_dir);
  for (int f = 0; f < 2; ++f) unlink(input_path[f]);
  rmdir(root_dir);
}

int LLVMFuzzerInitialize(int* argc, char*** argv) {
  (void)argc;
  (void)argv;
  const char* base = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
  snprintf(root_dir, sizeof root_dir, "%s/egk_fuzz_merge_%ld", base, (long)getpid());
  snprintf(out_dir, sizeof out_dir, "%s/out", root_dir);
  if (mkdir(root_dir, 0700) != 0 || mkdir(out_dir, 0700) != 0) abort();
  atexit(remove_work_folder);
  for (int f = 0; f < 2; ++f) snprintf(input_path[f], sizeof input_path[f], "%s/part%d.vdb", root_dir, f);
  snprintf(out_path, sizeof out_path, "%s/merged.vdb", out_dir);
  snprintf(again_path, sizeof again_path, "%s/again.vdb", out_dir);
  size_t plugins = 0;
  if (egk_plugin_count(&plugins) != EGK_OK || plugins == 0) { /* loads the plugins before fuzzing */
    fprintf(stderr, "fuzz_merge: no plugins: %s\n", egk_last_error_message());
    abort();
  }
  return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 2) return 0;
  const size_t declared = (size_t)data[0] | (size_t)data[1] << 8;
  const size_t first = declared < size - 2 ? declared : size - 2, second = size - 2 - first;
  if (!write_file(input_path[0], data + 2, first)) abort();
  if (second > 0 && !write_file(input_path[1], data + 2 + first, second)) abort();
  const char* inputs[2] = {input_path[0], input_path[1]};
  egk_export_options options;
  egk_export_options_default_v2(&options);
  options.format = "vdb";
  options.threads = 1;
  const egk_status status = egk_merge_files(inputs, second > 0 ? 2 : 1, out_path, &options);
  const char* message = egk_last_error_message();
  if (status != EGK_OK) {
    if (!message || !*message) abort();      /* a refusal says why */
    if (entries_of_out_dir(1) != 0) abort(); /* and leaves no output and no temporary file */
    return 0;
  }
  if (entries_of_out_dir(0) != 1 || access(out_path, R_OK) != 0) abort();
  const char* merged[1] = {out_path};
  if (egk_merge_files(merged, 1, again_path, &options) != EGK_OK) {
    fprintf(stderr, "fuzz_merge: egk cannot read its own merge: %s\n", egk_last_error_message());
    abort();
  }
  entries_of_out_dir(1);
  return 0;
}
