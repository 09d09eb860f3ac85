/* libFuzzer target for the egk program's kernel CSV reader (--kernels; examples/egk/kernel_csv.c, linked
 * in directly): the input is written to a file on tmpfs and read. A refused file must give a message
 * that names the file and is printable ASCII only (no byte of the input echoed raw), of bounded length;
 * an accepted one must hold at least one kernel, no more than the file has room for, each finite with
 * semi-axes in [1e-100, 1e100]. Before fuzzing, a folder and a FIFO must be refused at once.
 * Build: cmake -DEGK_FUZZ=ON (docs/reliability.md). */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "kernel_csv.h"

static char path[256];

static int write_file(const char* name, const uint8_t* data, size_t size) {
  FILE* file = fopen(name, "wb");
  if (!file) return 0;
  const int ok = fwrite(data, 1, size, file) == size;
  return fclose(file) == 0 && ok;
}

/* A refusal's message: starts with the path, printable ASCII, well under its buffer. */
static void check_message(const char* message, size_t buffer_size, const char* name) {
  const size_t length = strlen(message);
  if (strncmp(message, name, strlen(name)) != 0 || length + 1 >= buffer_size) abort();
  for (size_t n = 0; n < length; ++n)
    if ((unsigned char)message[n] < 0x20 || (unsigned char)message[n] > 0x7e) abort();
}

static int finite_kernel(const egk_kernel* k) {
  int ok = k->struct_size == sizeof *k && isfinite(k->value) && isfinite(k->energy) && isfinite(k->amplitude);
  for (int a = 0; a < 3; ++a)
    ok = ok && isfinite(k->center[a]) && k->axes[a] >= 1e-100 && k->axes[a] <= 1e100;
  for (int e = 0; e < 9; ++e) ok = ok && isfinite(k->rotation[e]);
  return ok;
}

/* A folder and a FIFO are refused without blocking (a blocked read would hang this process). */
static void check_not_regular(const char* directory) {
  char fifo[300], message[1024];
  snprintf(fifo, sizeof fifo, "%s/egk_fuzz_kernels_%ld.fifo", directory, (long)getpid());
  unlink(fifo);
  if (mkfifo(fifo, 0600) != 0) abort();
  const char* names[2] = {directory, fifo};
  for (int n = 0; n < 2; ++n) {
    size_t count = 99;
    if (read_kernel_csv_message(names[n], &count, message, sizeof message) || count != 0) abort();
    check_message(message, sizeof message, names[n]);
  }
  unlink(fifo);
}

static void remove_input(void) {
  unlink(path);
}

int LLVMFuzzerInitialize(int* argc, char*** argv) {
  (void)argc;
  (void)argv;
  const char* directory = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
  snprintf(path, sizeof path, "%s/egk_fuzz_kernels_%ld.csv", directory, (long)getpid());
  check_not_regular(directory);
  atexit(remove_input);
  return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (!write_file(path, data, size)) abort();
  char message[1024];
  size_t count = 99;
  egk_kernel* kernels = read_kernel_csv_message(path, &count, message, sizeof message);
  if (!kernels) {
    if (count != 0) abort();
    check_message(message, sizeof message, path);
    return 0;
  }
  if (message[0] != '\0' || count == 0 || count > size / 38 + 1) abort(); /* a row needs >= 38 bytes */
  for (size_t n = 0; n < count; ++n)
    if (!finite_kernel(&kernels[n])) abort();
  free(kernels);
  return 0;
}
