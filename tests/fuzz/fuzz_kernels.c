/* libFuzzer target for the kernel CSV reader (plugins/read_kernels_csv.cpp) through egk_ensemble_load:
 * the input is written to a file on tmpfs; its x, y, z columns are read as points (the point CSV reader,
 * which finds them by name; a fixed tetrahedron where that fails), then the file is loaded as kernels for
 * those points. A refused file must leave no ensemble and give a non-empty message that is printable ASCII
 * only (no byte of the input echoed raw), of bounded length; an accepted one must hold one kernel per
 * point, no more than the file has room for, each finite with semi-axes in [1e-100, 1e100]. Before
 * fuzzing, a folder and a FIFO must be refused at once, with a message naming them.
 * Build: cmake -DEGK_FUZZ=ON (docs/reliability.md). */
#define _POSIX_C_SOURCE 200809L
#include <egk/egk.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static char path[256];

static int write_file(const char* name, const uint8_t* data, size_t size) {
  FILE* file = fopen(name, "wb");
  if (!file) return 0;
  const int ok = fwrite(data, 1, size, file) == size;
  return fclose(file) == 0 && ok;
}

/* A refusal's message: non-empty, printable ASCII, of bounded length; it names `name` if given. */
static void check_message(const char* name) {
  const char* message = egk_last_error_message();
  const size_t length = strlen(message);
  if (length == 0 || length > 4096 || (name && !strstr(message, name))) abort();
  for (size_t n = 0; n < length; ++n)
    if ((unsigned char)message[n] < 0x20 || (unsigned char)message[n] > 0x7e) abort();
}

static int finite_kernel(const egk_kernel* k) {
  int ok = isfinite(k->value) && isfinite(k->energy) && isfinite(k->amplitude) && isfinite(k->coefficient);
  for (int a = 0; a < 3; ++a)
    ok = ok && isfinite(k->center[a]) && k->axes[a] >= 1e-100 && k->axes[a] <= 1e100 &&
         isfinite(k->gradient[a]);
  for (int e = 0; e < 9; ++e) ok = ok && isfinite(k->rotation[e]);
  return ok;
}

/* Loads name as a kernel CSV for context's points; the ensemble or NULL (its refusal checked). */
static egk_ensemble load(egk_context context, const char* name, const char* named) {
  egk_load_options options;
  egk_load_options_default(&options);
  options.format = "csv";
  egk_ensemble ensemble = (egk_ensemble)(void*)&options; /* must become NULL on failure */
  const egk_status status = egk_ensemble_load(context, name, &options, NULL, &ensemble);
  if (status != EGK_OK) {
    if (ensemble) abort();
    check_message(named);
    return NULL;
  }
  if (!ensemble) abort();
  return ensemble;
}

static egk_context tetrahedron(void) {
  static const double x[4] = {0, 1, 0, 0}, y[4] = {0, 0, 1, 0}, z[4] = {0, 0, 0, 1};
  egk_context context = NULL;
  if (egk_context_create(&context) != EGK_OK ||
      egk_context_set_points(context, x, y, z, 4, 0, EGK_ARRAY_COPY) != EGK_OK)
    abort();
  return context;
}

/* A folder and a FIFO are refused without blocking (a blocked read would hang this process). */
static void check_not_regular(const char* directory) {
  char fifo[300];
  snprintf(fifo, sizeof fifo, "%s/egk_fuzz_kernels_%ld.fifo", directory, (long)getpid());
  unlink(fifo);
  if (mkfifo(fifo, 0600) != 0) abort();
  egk_context context = tetrahedron();
  const char* names[2] = {directory, fifo};
  for (int n = 0; n < 2; ++n)
    if (load(context, names[n], names[n])) abort();
  egk_context_release(context);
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
  egk_context context = NULL;
  if (egk_context_create(&context) != EGK_OK) abort();
  egk_read_options read;
  egk_read_options_default(&read);
  read.format = "csv";
  size_t points = 0;
  if (egk_read_file(context, path, &read) != EGK_OK ||
      egk_context_get_info(context, &points, NULL, NULL) != EGK_OK || points < 4) {
    egk_context_release(context);
    context = tetrahedron();
  }
  egk_ensemble ensemble = load(context, path, NULL);
  if (ensemble) {
    size_t count = 0;
    if (egk_context_get_info(context, &points, NULL, NULL) != EGK_OK ||
        egk_ensemble_count(ensemble, &count) != EGK_OK || count != points || count == 0 ||
        count > size / 38 + 1) /* a row needs >= 38 bytes */
      abort();
    for (size_t n = 0; n < count; ++n) {
      egk_kernel k;
      k.struct_size = sizeof k;
      if (egk_ensemble_get_kernel(ensemble, n, &k) != EGK_OK || !finite_kernel(&k)) abort();
    }
    egk_ensemble_release(ensemble);
  }
  egk_context_release(context);
  return 0;
}
