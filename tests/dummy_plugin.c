/* Dummy plugins for the plugin-ABI test: DUMMY_GOOD registers a reader "dummy" that makes a unit
 * tetrahedron (a descriptor written for ABI 2, compiled against this header: struct_size 0); DUMMY_OLD is
 * a plugin as egk 0.2 built it (ABI 2, the descriptor ending at `exporters`) with the reader "dummy_old";
 * DUMMY_KERNELS an ABI 3 plugin with the kernel reader "dummy" (four spheres on the unit tetrahedron's
 * points). DUMMY_BAD declares a wrong ABI version, DUMMY_NULLREADERS three readers but no array,
 * DUMMY_HUGECOUNT 2^40 exporters, DUMMY_BADSIZE a struct_size no release had, DUMMY_ZEROSIZE kernel readers
 * behind a struct_size of 0: each must be refused without reading what it points to. */
#include <egk/egk_plugin.h>

static egk_status read_dummy(egk_context context, const char* path, const egk_read_options* options) {
  (void)path;
  (void)options;
  static const double x[4] = {0, 1, 0, 0}, y[4] = {0, 0, 1, 0}, z[4] = {0, 0, 0, 1};
  return egk_context_set_points(context, x, y, z, 4, 0, EGK_ARRAY_COPY);
}

static egk_status read_dummy_kernels(const char* path, const egk_load_options* options,
                                     egk_kernel_sink_fn sink, void* sink_data) {
  (void)path;
  (void)options;
  static const double centers[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  for (int n = 0; n < 4; ++n) {
    egk_kernel k = {sizeof k};
    for (int a = 0; a < 3; ++a) k.center[a] = centers[n][a], k.axes[a] = 0.5, k.rotation[4 * a] = 1.0;
    k.value = n;
    k.coefficient = n;
    k.amplitude = 1.0;
    const egk_status status = sink(sink_data, &k, 1);
    if (status != EGK_OK) return status;
  }
  return EGK_OK;
}

static const egk_reader_desc readers[] = {{"dummy", "dummy", "test reader", read_dummy}};
static const egk_kernel_reader_desc kernel_readers[] = {
    {"dummy", "dummyk", "test kernel reader", read_dummy_kernels}};

#if defined(DUMMY_GOOD)
static const egk_plugin_desc plugin = {EGK_PLUGIN_ABI_VERSION, "dummy_good", 1, readers, 0, 0};
#elif defined(DUMMY_OLD)
/* egk 0.2's egk_plugin_desc, as a plugin built then has it. */
static const struct {
  uint32_t abi_version;
  const char* name;
  size_t reader_count;
  const egk_reader_desc* readers;
  size_t exporter_count;
  const egk_exporter_desc* exporters;
} old_plugin = {
    2u, "dummy_old", 1, (const egk_reader_desc[]){{"dummy_old", "dummyold", "0.2 reader", read_dummy}}, 0, 0};
#define plugin (*(const egk_plugin_desc*)(const void*)&old_plugin)
#elif defined(DUMMY_KERNELS)
static const egk_plugin_desc plugin = {
    EGK_PLUGIN_ABI_VERSION, "dummy_kernels", 0, 0, 0, 0, sizeof(egk_plugin_desc), 1, kernel_readers};
#elif defined(DUMMY_NULLREADERS)
static const egk_plugin_desc plugin = {EGK_PLUGIN_ABI_VERSION, "dummy_nullreaders", 3, 0, 0, 0};
#elif defined(DUMMY_HUGECOUNT)
static const egk_plugin_desc plugin = {
    EGK_PLUGIN_ABI_VERSION, "dummy_hugecount", 0, 0, (size_t)1 << 40, (const egk_exporter_desc*)readers};
#elif defined(DUMMY_BADSIZE)
static const egk_plugin_desc plugin = {EGK_PLUGIN_ABI_VERSION, "dummy_badsize", 0, 0, 0, 0, 12345, 1,
                                       kernel_readers};
#elif defined(DUMMY_ZEROSIZE)
static const egk_plugin_desc plugin = {EGK_PLUGIN_ABI_VERSION, "dummy_zerosize", 0, 0, 0, 0, 0, 1,
                                       kernel_readers};
#else
static const egk_plugin_desc plugin = {100u, "dummy_bad", 1, readers, 0, 0}; /* no such version */
#endif

EGK_PLUGIN_EXPORT const egk_plugin_desc* egk_plugin_entry(void) {
  return &plugin;
}
