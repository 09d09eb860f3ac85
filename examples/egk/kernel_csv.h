/* The kernel CSV reader of the egk program (kernel_csv.c). */
#ifndef EGK_KERNEL_CSV_H
#define EGK_KERNEL_CSV_H
#include <egk/egk.h>
#include <stddef.h>

/* Reads a kernel CSV (19 or 20 columns); malloc'ed array of *count >= 1 kernels, or NULL with a message
 * on stderr. */
egk_kernel* read_kernel_csv(const char* path, size_t* count);

/* The same, with the message (naming the path, line and column; printable ASCII only) in message
 * instead of on stderr; message is "" on success. */
egk_kernel* read_kernel_csv_message(const char* path, size_t* count, char* message, size_t message_size);

#endif
