/* Fits 64 points of a jittered lattice through an installed egk and exports them with an installed
 * plugin (found in <libdir>/egk/plugins): what an adopting code does first. */
#include <egk/egk.h>
#include <stdio.h>

int main(int argc, char** argv) {
  if (argc != 2) return fprintf(stderr, "usage: consumer OUT.csv\n"), 2;
  double xyz[3 * 64];
  for (int i = 0; i < 64; ++i) {
    xyz[3 * i] = i % 4 + 0.01 * (i % 7), xyz[3 * i + 1] = (i / 4) % 4, xyz[3 * i + 2] = i / 16 + 0.02 * (i % 3);
  }
  egk_context context = NULL;
  egk_ensemble ensemble = NULL;
  egk_status status = egk_context_create(&context);
  if (status == EGK_OK) status = egk_context_set_points(context, xyz, xyz + 1, xyz + 2, 64, 24, EGK_ARRAY_BORROW);
  if (status == EGK_OK) status = egk_fit(context, NULL, &ensemble);
  if (status == EGK_OK) status = egk_export_file(ensemble, argv[1], NULL);
  if (status != EGK_OK) return fprintf(stderr, "consumer: %s\n", egk_last_error_message()), 1;
  size_t count = 0;
  egk_ensemble_count(ensemble, &count);
  printf("consumer: egk %s, %zu kernels written to %s\n", egk_version_string(), count, argv[1]);
  egk_ensemble_release(ensemble);
  egk_context_release(context);
  return 0;
}
