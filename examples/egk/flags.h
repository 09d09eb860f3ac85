/* The egk program's flag table and parser (flags.c). */
#ifndef EGK_FLAGS_H
#define EGK_FLAGS_H
#include <stdio.h>

#include "cli.h"

enum { CMD_FIT = 1, CMD_EVAL = 2, CMD_RENDER = 4, CMD_DEMO = 8, CMD_MERGE = 16 };

typedef struct flag_spec {
  const char* name;
  const char* value_name; /* NULL: a switch */
  unsigned commands;      /* CMD_* bits */
  const char* group;
  const char* help;
  const char* default_text; /* NULL: printed from the library's _default() functions */
  int (*apply)(cli_args* args, const char* flag, const char* value); /* 0, or 2 after a message */
} flag_spec;

const flag_spec* flag_table(size_t* count);
unsigned command_bit(const char* name); /* 0 for an unknown command */
void print_command_help(FILE* out, unsigned command);
void print_command_markdown(FILE* out, unsigned command);

/* 0, 2 after a usage message, or -1 after printing the command's help. */
int parse_args(int argc, char** argv, cli_args* args);
/* The library's checks of the options the command uses: 0, or 2 after its message. */
int check_options(cli_args* args);

#endif
