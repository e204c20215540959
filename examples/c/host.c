/* The example on a hosted system: output to stdout. */
#include <stdio.h>

#include "example.h"

void rg_example_write(const char *s) { fputs(s, stdout); }

int main(void) { return rg_example_run(); }
