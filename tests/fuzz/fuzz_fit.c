/* libFuzzer target for the C ABI fit entry: arbitrary arrays through egk_context_set_* and egk_fit.
 *
 * Input: byte 0 picks the point count (1..48), byte 1 the method/topology/energy/ghosts, byte 2 how the
 * coordinates are decoded (raw IEEE doubles, so NaN, Inf, denormals and 1e300 all come; or small
 * integers, so duplicates, coplanar and collinear sets are common), byte 3 whether values, cells
 * (raw int64 indices, possibly out of range) or a structured grid are set. Whatever egk_fit returns,
 * the process must not crash or leak, a refusal must leave no ensemble and give a message, and every
 * kernel of an accepted fit must be finite with positive semi-axes and an orthonormal rotation. */
#include <egk/egk.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
  const uint8_t* data;
  size_t size, at;
} Reader;

static uint8_t next_byte(Reader* in) {
  return in->at < in->size ? in->data[in->at++] : 0;
}

static double next_double(Reader* in, int raw) {
  if (raw) {
    uint8_t bytes[8];
    for (int k = 0; k < 8; ++k) bytes[k] = next_byte(in);
    double value;
    memcpy(&value, bytes, sizeof value);
    return value;
  }
  return (double)((int)next_byte(in) % 8) * 0.5; /* a coarse lattice: many ties */
}

static int64_t next_index(Reader* in, size_t count, int raw) {
  if (raw) {
    uint64_t value = 0;
    for (int k = 0; k < 8; ++k) value = value << 8 | next_byte(in);
    return (int64_t)value;
  }
  return count ? (int64_t)(next_byte(in) % count) : 0;
}

static void reject(const egk_kernel* k, const char* why) {
  fprintf(stderr, "fuzz_fit: kernel %s: centre %g %g %g axes %g %g %g value %g flags %u energy %g\n", why,
          k->center[0], k->center[1], k->center[2], k->axes[0], k->axes[1], k->axes[2], k->value, k->flags,
          k->energy);
  abort();
}

static void check_kernel(const egk_kernel* k) {
  for (int i = 0; i < 3; ++i)
    if (!isfinite(k->center[i]) || !isfinite(k->axes[i]) || !(k->axes[i] > 0.0)) reject(k, "centre/axes");
  for (int i = 0; i < 9; ++i)
    if (!isfinite(k->rotation[i]) || !isfinite(k->quadric[i])) reject(k, "rotation/quadric not finite");
  if (!isfinite(k->value) || !isfinite(k->amplitude)) reject(k, "value/amplitude not finite");
  if (k->flags & EGK_KERNEL_GHOST_POINT) return;
  for (int r = 0; r < 3; ++r) /* R^T R = I */
    for (int c = 0; c < 3; ++c) {
      double dot = 0.0;
      for (int i = 0; i < 3; ++i) dot += k->rotation[3 * i + r] * k->rotation[3 * i + c];
      if (fabs(dot - (r == c)) > 1e-6) reject(k, "rotation not orthonormal");
    }
}

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Reader in = {data, size, 0};
  const size_t count = 1 + next_byte(&in) % 48;
  const uint8_t choice = next_byte(&in), decoding = next_byte(&in), extras = next_byte(&in);
  const int raw = decoding & 1;
  double* xyz = malloc(3 * count * sizeof(double));
  double* values = malloc(count * sizeof(double));
  for (size_t i = 0; i < 3 * count; ++i) xyz[i] = next_double(&in, raw);
  for (size_t i = 0; i < count; ++i) values[i] = next_double(&in, raw && (decoding & 2));

  egk_context context = NULL;
  if (egk_context_create(&context) != EGK_OK) abort();
  egk_context_set_points(context, xyz, xyz + 1, xyz + 2, count, 3 * sizeof(double), EGK_ARRAY_BORROW);
  if (extras & 1) egk_context_set_values(context, values, count, 0, EGK_ARRAY_BORROW);
  if (extras & 2) {
    const size_t tets = 1 + next_byte(&in) % 32;
    int64_t* indices = malloc(4 * tets * sizeof(int64_t));
    for (size_t i = 0; i < 4 * tets; ++i) indices[i] = next_index(&in, count, extras & 4);
    egk_context_set_tetrahedra(context, indices, tets, EGK_ARRAY_COPY);
    free(indices);
  } else if (extras & 8) {
    egk_context_set_structured(context, 1 + next_byte(&in) % 6, 1 + next_byte(&in) % 6,
                               1 + next_byte(&in) % 6);
  }

  egk_fit_options options;
  egk_fit_options_default_v2(&options);
  options.method = (egk_method)(choice % 4);
  options.topology = (egk_topology)((choice >> 2) % 3);
  options.energy = (egk_energy)((choice >> 4) & 1);
  options.ghosts = (choice >> 5) & 1;
  options.threads = 1;
  options.max_iterations = 20;
  egk_ensemble ensemble = NULL;
  const egk_status status = egk_fit(context, &options, &ensemble);
  if (status != EGK_OK) {
    const char* message = egk_last_error_message();
    if (ensemble != NULL || !message || !*message) abort();
  } else {
    size_t kernels = 0;
    if (egk_ensemble_count(ensemble, &kernels) != EGK_OK || kernels != count) abort();
    for (size_t i = 0; i < kernels; ++i) {
      egk_kernel kernel;
      kernel.struct_size = sizeof kernel;
      if (egk_ensemble_get_kernel(ensemble, i, &kernel) != EGK_OK) abort();
      check_kernel(&kernel);
    }
  }
  egk_ensemble_release(ensemble);
  egk_context_release(context);
  free(xyz);
  free(values);
  return 0;
}
