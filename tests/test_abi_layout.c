/* The C ABI lock, at compile time: enum values, flag bits and struct sizes (x86_64 / aarch64 LP64) are
 * pinned here. A change that breaks this file changes the ABI: it needs a new struct_size-checked struct
 * version, a SONAME bump, and this file and tests/abi/egk.symbols updated in the same commit. At run time
 * it also checks that every *_default() sets struct_size to the size the caller compiled with. */
#include <egk/egk_plugin.h>
#include <stddef.h>
#include <stdio.h>

#define PIN(expr) _Static_assert(expr, #expr)

PIN(EGK_OK == 0);
PIN(EGK_CELL_DATA_AVERAGE == 0);
PIN(EGK_CELL_DATA_CENTERS == 1);
PIN(EGK_ERROR_INVALID_ARGUMENT == 1);
PIN(EGK_ERROR_NULL_POINTER == 2);
PIN(EGK_ERROR_STRUCT_SIZE == 3);
PIN(EGK_ERROR_TOO_FEW_POINTS == 4);
PIN(EGK_ERROR_DEGENERATE == 5);
PIN(EGK_ERROR_NONFINITE == 6);
PIN(EGK_ERROR_CANCELLED == 7);
PIN(EGK_ERROR_OUT_OF_MEMORY == 8);
PIN(EGK_ERROR_IO == 9);
PIN(EGK_ERROR_FORMAT == 10);
PIN(EGK_ERROR_PLUGIN == 11);
PIN(EGK_ERROR_NOT_FOUND == 12);
PIN(EGK_ERROR_OUT_OF_RANGE == 13);
PIN(EGK_ERROR_INTERNAL == 14);
PIN(EGK_ARRAY_BORROW == 0);
PIN(EGK_ARRAY_COPY == 1);
PIN(EGK_METHOD_LM == 0);
PIN(EGK_METHOD_PRAXIS == 1);
PIN(EGK_METHOD_PCA == 2);
PIN(EGK_METHOD_ISOTROPIC == 3);
PIN(EGK_ENERGY_DEFAULT == 0);
PIN(EGK_ENERGY_PAPER == 1);
PIN(EGK_TOPOLOGY_AUTO == 0);
PIN(EGK_TOPOLOGY_DELAUNAY == 1);
PIN(EGK_TOPOLOGY_CELLS == 2);
PIN(EGK_PHASE_TRIANGULATE == 0);
PIN(EGK_PHASE_GUIDES == 1);
PIN(EGK_PHASE_FIT == 2);
PIN(EGK_FIELD_WEIGHT == 0);
PIN(EGK_FIELD_VALUE_SUM == 1);
PIN(EGK_FIELD_DENSITY == 2);
PIN(EGK_FIELD_INSIDE == 3);
PIN(EGK_FIELD_LINEAR == 4);
PIN(EGK_RENDER_XRAY == 0);
PIN(EGK_RENDER_COMPOSITE == 1);
PIN(EGK_IMAGE_WEIGHT == 0);
PIN(EGK_IMAGE_VALUE == 1);
PIN(EGK_IMAGE_NORMALISED == 2);
PIN(EGK_PLUGIN_READER == 0);
PIN(EGK_PLUGIN_EXPORTER == 1);
PIN(EGK_PLUGIN_KERNEL_READER == 2);
PIN(EGK_KERNEL_DUPLICATE == 1u);
PIN(EGK_KERNEL_PCA_FALLBACK == 2u);
PIN(EGK_KERNEL_BOUNDED == 4u);
PIN(EGK_KERNEL_DEGENERATE == 8u);
PIN(EGK_KERNEL_BOUNDARY == 16u);
PIN(EGK_KERNEL_FAR_GUIDE == 32u);
PIN(EGK_PLUGIN_ABI_VERSION == 3u);
PIN(EGK_VERSION_MAJOR == 0);
PIN(sizeof(egk_array_mode) == 4);
PIN(sizeof(egk_energy) == 4);
PIN(sizeof(egk_eval_options) == 104);
PIN(sizeof(egk_eval_stats) == 136);
PIN(sizeof(egk_export_options) == 176);
PIN(sizeof(egk_exporter_desc) == 40);
PIN(sizeof(egk_fit_options) == 112);
PIN(offsetof(egk_fit_options, compact) == 104);
/* 0.2 structs end where the fields appended in 0.3 begin. */
PIN(offsetof(egk_fit_options, refine) == 96);
PIN(offsetof(egk_kernel, coefficient) == 264);
PIN(offsetof(egk_fit_stats, terms) == 184);
PIN(EGK_TERMS_PLAIN == 0);
PIN(EGK_TERMS_FIRST_ORDER == 1);
PIN(EGK_TERMS_INTERPOLATING == 2);
PIN(sizeof(egk_fit_stats) == 256);
PIN(offsetof(egk_fit_stats, median_spacing) == 248);
PIN(sizeof(egk_image_channel) == 4);
PIN(sizeof(egk_image_info) == 136);
PIN(offsetof(egk_image_info, clipped) == 128);
PIN(sizeof(egk_kernel) == 296);
PIN(sizeof(egk_method) == 4);
PIN(sizeof(egk_plugin_desc) == 72);
/* A plugin of ABI 2 (egk 0.2) has the descriptor up to `exporters`: the fields of ABI 3 begin there. */
PIN(offsetof(egk_plugin_desc, struct_size) == 48);
PIN(offsetof(egk_plugin_desc, kernel_readers) == 64);
PIN(sizeof(egk_kernel_reader_desc) == 32);
PIN(sizeof(egk_load_options) == 16);
PIN(sizeof(egk_plugin_info) == 48);
PIN(sizeof(egk_read_options) == 40);
PIN(offsetof(egk_read_options, step) == 32); /* 0.2 ends here */
PIN(sizeof(egk_cell_data) == 4);
PIN(sizeof(egk_reader_desc) == 32);
PIN(sizeof(egk_refine_options) == 32);
PIN(sizeof(egk_refine_stats) == 56);
PIN(sizeof(egk_render_mode) == 4);
PIN(sizeof(egk_render_options) == 168);
PIN(offsetof(egk_render_options, clip) == 160); /* 0.2 ends here */
PIN(sizeof(egk_status) == 4);
PIN(sizeof(egk_topology) == 4);
PIN(sizeof(egk_volume_field) == 4);
PIN(offsetof(egk_kernel, amplitude) == 248);
PIN(offsetof(egk_fit_options, warm_start) == 88);
PIN(offsetof(egk_export_options, iso_level) == 144);
PIN(offsetof(egk_export_options, progress) == 152);
PIN(offsetof(egk_export_options, progress_user_data) == 160);
PIN(offsetof(egk_export_options, gltf_splats) == 168);
PIN(offsetof(egk_plugin_desc, abi_version) == 0);

int main(void) {
  int failures = 0;
#define DEFAULT_SIZE(type, fn)                                                                   \
  do {                                                                                           \
    type options;                                                                                \
    options.struct_size = 0;                                                                     \
    if (fn(&options) != EGK_OK || options.struct_size != sizeof(type)) {                         \
      printf("%s sets struct_size %zu, expected %zu\n", #fn, options.struct_size, sizeof(type)); \
      ++failures;                                                                                \
    }                                                                                            \
  } while (0)
  DEFAULT_SIZE(egk_fit_options, egk_fit_options_default_v2);
  DEFAULT_SIZE(egk_eval_options, egk_eval_options_default);
  DEFAULT_SIZE(egk_refine_options, egk_refine_options_default);
  DEFAULT_SIZE(egk_render_options, egk_render_options_default_v2);
  DEFAULT_SIZE(egk_read_options, egk_read_options_default_v2);
  DEFAULT_SIZE(egk_export_options, egk_export_options_default_v2);
  DEFAULT_SIZE(egk_load_options, egk_load_options_default);
  if (egk_version() != EGK_VERSION_NUMBER)
    printf("egk_version() %u, header %d\n", egk_version(), EGK_VERSION_NUMBER), ++failures;
  printf(
      "ABI layout: %d enum values and flags, %d struct sizes pinned at compile time; %d run-time failures\n",
      51, 30, failures);
  return failures ? 1 : 0;
}
