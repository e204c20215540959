/* What the example needs from its platform, and what it gives it. */
#ifndef RG_EXAMPLE_H
#define RG_EXAMPLE_H

/* Writes a NUL-terminated string to the platform's output. */
void rg_example_write(const char *s);

/* Runs the example; 0 on success. */
int rg_example_run(void);

#endif
