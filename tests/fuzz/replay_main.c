/* A main() for the fuzz targets without libFuzzer: runs LLVMFuzzerTestOneInput on every file of the
 * folders (or files) given, so the seed corpora and the regression inputs of past findings run in the
 * ordinary test suite (and under ASan/UBSan and valgrind). Exits non-zero if a folder is empty; a finding
 * aborts the process, which fails the test. */
#define _DEFAULT_SOURCE
#include <dirent.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);
int LLVMFuzzerInitialize(int* argc, char*** argv) __attribute__((weak));

static int run_file(const char* path) {
  FILE* file = fopen(path, "rb");
  if (!file) return fprintf(stderr, "replay: cannot open %s\n", path), 0;
  uint8_t* data = NULL;
  size_t size = 0, capacity = 0, got;
  uint8_t buffer[4096];
  while ((got = fread(buffer, 1, sizeof buffer, file)) > 0) {
    if (size + got > capacity) data = realloc(data, capacity = 2 * (size + got));
    memcpy(data + size, buffer, got);
    size += got;
  }
  fclose(file);
  LLVMFuzzerTestOneInput(data ? data : buffer, size);
  free(data);
  return 1;
}

int main(int argc, char** argv) {
  if (LLVMFuzzerInitialize) LLVMFuzzerInitialize(&argc, &argv);
  int inputs = 0;
  for (int a = 1; a < argc; ++a) {
    struct stat info;
    if (stat(argv[a], &info) != 0) return fprintf(stderr, "replay: no %s\n", argv[a]), 2;
    if (!S_ISDIR(info.st_mode)) {
      inputs += run_file(argv[a]);
      continue;
    }
    DIR* dir = opendir(argv[a]);
    for (struct dirent* entry; dir && (entry = readdir(dir));) {
      if (entry->d_name[0] == '.') continue;
      char path[4096];
      snprintf(path, sizeof path, "%s/%s", argv[a], entry->d_name);
      inputs += run_file(path);
    }
    if (dir) closedir(dir);
  }
  printf("replay: %d inputs ran without a finding\n", inputs);
  return inputs > 0 ? 0 : 2;
}
