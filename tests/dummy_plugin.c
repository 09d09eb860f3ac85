/* Dummy plugins for the plugin-ABI test: DUMMY_GOOD registers a reader "dummy" that makes a unit
 * tetrahedron; DUMMY_BAD declares a wrong ABI version, DUMMY_NULLREADERS three readers but no array,
 * DUMMY_HUGECOUNT 2^40 exporters: each must be refused without reading what it points to. */
#include <egk/egk_plugin.h>

static egk_status read_dummy(egk_context context, const char* path, const egk_read_options* options) {
  (void)path;
  (void)options;
  static const double x[4] = {0, 1, 0, 0}, y[4] = {0, 0, 1, 0}, z[4] = {0, 0, 0, 1};
  return egk_context_set_points(context, x, y, z, 4, 0, EGK_ARRAY_COPY);
}

static const egk_reader_desc readers[] = {{"dummy", "dummy", "test reader", read_dummy}};

#if defined(DUMMY_GOOD)
static const egk_plugin_desc plugin = {EGK_PLUGIN_ABI_VERSION, "dummy_good", 1, readers, 0, 0};
#elif defined(DUMMY_NULLREADERS)
static const egk_plugin_desc plugin = {EGK_PLUGIN_ABI_VERSION, "dummy_nullreaders", 3, 0, 0, 0};
#elif defined(DUMMY_HUGECOUNT)
static const egk_plugin_desc plugin = {
    EGK_PLUGIN_ABI_VERSION, "dummy_hugecount", 0, 0, (size_t)1 << 40, (const egk_exporter_desc*)readers};
#else
static const egk_plugin_desc plugin = {EGK_PLUGIN_ABI_VERSION + 98, "dummy_bad", 1, readers, 0, 0};
#endif

EGK_PLUGIN_EXPORT const egk_plugin_desc* egk_plugin_entry(void) {
  return &plugin;
}
