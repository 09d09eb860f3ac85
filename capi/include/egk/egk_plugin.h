/* egk plugin ABI: what a reader or exporter shared object exports.
 *
 * A plugin is a shared object named egk_plugin_<name>.so that exports one C symbol,
 *     const egk_plugin_desc* egk_plugin_entry(void);
 * returning a static descriptor. egk checks desc->abi_version (EGK_PLUGIN_ABI_VERSION, or 2: a plugin
 * built against egk 0.2) before it reads anything else, then registers the readers, exporters and kernel
 * readers it lists. Plugins are never unloaded.
 * A plugin talks to egk only through the public API (egk.h), which it links against.
 */
#ifndef EGK_EGK_PLUGIN_H
#define EGK_EGK_PLUGIN_H

#include "egk.h"

#ifdef __cplusplus
extern "C" {
#endif

/* 2: egk_exporter_desc gained `merge` (egk 0.2). 3: egk_plugin_desc gained struct_size and the kernel
 * readers (egk 0.3). Plugins of version 2 still load (their descriptor ends at `exporters`); plugins of
 * any other version are refused. */
#define EGK_PLUGIN_ABI_VERSION 3u
#define EGK_PLUGIN_ENTRY_SYMBOL "egk_plugin_entry"

#if defined(__GNUC__)
#define EGK_PLUGIN_EXPORT __attribute__((visibility("default")))
#else
#define EGK_PLUGIN_EXPORT
#endif

/* Fills context from path (and options->aux_path). Called on a fresh, empty context: on failure egk
 * discards it, so a reader need not clean up what it set. Report errors with egk_plugin_error. */
typedef egk_status (*egk_reader_fn)(egk_context context, const char* path, const egk_read_options* options);

/* Writes ensemble to path. Report errors with egk_plugin_error. */
typedef egk_status (*egk_exporter_fn)(egk_ensemble ensemble, const char* path,
                                      const egk_export_options* options);

typedef struct egk_reader_desc {
  const char* name;       /* unique, lower case: "plot3d" */
  const char* extensions; /* ';'-separated, lower case, no dots: "bin;xyz;x" */
  const char* description;
  egk_reader_fn read;
} egk_reader_desc;

/* Optional: combines files this exporter wrote (e.g. one per MPI rank) into path, as if one ensemble of
 * all their kernels had been written (see egk_merge_files). Report errors with egk_plugin_error. */
typedef egk_status (*egk_merge_fn)(const char* const* inputs, size_t input_count, const char* path,
                                   const egk_export_options* options);

typedef struct egk_exporter_desc {
  const char* name;
  const char* extensions;
  const char* description;
  egk_exporter_fn write;
  egk_merge_fn merge; /* NULL if the format cannot be merged */
} egk_exporter_desc;

/* Hands kernels a kernel reader read to egk, in file order: count kernels of kernels[0].struct_size bytes
 * each (sizeof(egk_kernel), or the 0.2 struct's: then coefficient = value, gradient 0). A reader may call
 * it any number of times (once per kernel, say). It copies the kernels and returns EGK_OK, or a status
 * (with its message) that the reader must return at once. */
typedef egk_status (*egk_kernel_sink_fn)(void* sink_data, const egk_kernel* kernels, size_t count);

/* Reads the kernels of path and hands each to sink(sink_data, ...). egk makes the ensemble of them
 * (egk_ensemble_load) only if the reader returns EGK_OK; on failure what the sink got is discarded. Report
 * errors with egk_plugin_error. */
typedef egk_status (*egk_kernel_reader_fn)(const char* path, const egk_load_options* options,
                                           egk_kernel_sink_fn sink, void* sink_data);

typedef struct egk_kernel_reader_desc {
  const char* name;       /* unique among kernel readers, lower case: "csv" */
  const char* extensions; /* ';'-separated, lower case, no dots */
  const char* description;
  egk_kernel_reader_fn read;
} egk_kernel_reader_desc;

typedef struct egk_plugin_desc {
  uint32_t abi_version; /* EGK_PLUGIN_ABI_VERSION: must stay the first member */
  const char* name;
  size_t reader_count;
  const egk_reader_desc* readers;
  size_t exporter_count;
  const egk_exporter_desc* exporters;
  /* Since plugin ABI 3; fields are only ever appended after these, and egk reads only those that
   * struct_size covers. */
  size_t struct_size; /* sizeof(egk_plugin_desc); 0 (a descriptor written for ABI 2, zero-filled by the
                         compiler): nothing after `exporters` */
  size_t kernel_reader_count;
  const egk_kernel_reader_desc* kernel_readers;
} egk_plugin_desc;

typedef const egk_plugin_desc* (*egk_plugin_entry_fn)(void);

/* For plugins: records status and a printf-style message as the calling thread's last error (and
 * calls the error callback); returns status, so `return egk_plugin_error(EGK_ERROR_IO, ...)`. */
EGK_API egk_status egk_plugin_error(egk_status status, const char* format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

#ifdef __cplusplus
}
#endif
#endif /* EGK_EGK_PLUGIN_H */
