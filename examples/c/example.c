/* railgreen C example: one table, one kernel state in static storage, the
 * wheel loads of a few hundred steps; every step's displacements printed as
 * f32 bit patterns (so that a test can compare them bit for bit with the Rust
 * kernel). The same file runs on the host (host.c) and on a Cortex-M7
 * (m7/startup.c, under QEMU); the platform gives rg_example_write. */
#include <stdint.h>

#include "example.h"
#include "railgreen.h"

extern const uint8_t rg_example_table[];
extern const uint8_t rg_example_table_end[];

#ifndef RG_EXAMPLE_STEPS
#define RG_EXAMPLE_STEPS 200
#endif
/* Largest table this example accepts: N loads, H lags, M modes. */
#define MAX_LOADS 4
#define MAX_STATE_BYTES RG_KERNEL_STATE_BYTES(MAX_LOADS, 1024, 256)

static rg_table table;
static uint64_t state_storage[MAX_STATE_BYTES / 8];

static void write_uint(uint64_t v) {
  char buf[21];
  int i = 20;
  buf[i] = '\0';
  do {
    buf[--i] = (char)('0' + (int)(v % 10u));
    v /= 10u;
  } while (v != 0u && i > 0);
  rg_example_write(&buf[i]);
}

static void write_hex32(uint32_t v) {
  static const char digits[] = "0123456789abcdef";
  char buf[9];
  for (int i = 7; i >= 0; --i) {
    buf[i] = digits[v & 0xfu];
    v >>= 4;
  }
  buf[8] = '\0';
  rg_example_write(buf);
}

static void write_status(const char *what, rg_status s) {
  rg_example_write(what);
  rg_example_write(" ");
  write_uint((uint64_t)s);
  rg_example_write(" ");
  rg_example_write(rg_status_message((int32_t)s));
  rg_example_write("\n");
}

/* The test's load sequence: 75 kN static wheel loads plus steps of 5 kN, all
 * integers in N (exact in binary32, so the Rust side makes the same bits). */
static float load_n(uint32_t step, uint32_t wheel) {
  int32_t level = (int32_t)((step * 7u + wheel * 3u) % 11u) - 5;
  return 75e3f + 5e3f * (float)level;
}

int rg_example_run(void) {
  const size_t len = (size_t)(rg_example_table_end - rg_example_table);
  rg_kernel *kernel = NULL;

  /* Bad input first: each refused with its code, nothing changed. */
  write_status("truncated", rg_table_open(rg_example_table, len - 4u, &table));
  write_status("shifted", rg_table_open(rg_example_table + 1, len - 1u, &table));
  write_status("unopened", rg_kernel_init(&table, (uint8_t *)state_storage,
                                          sizeof state_storage, &kernel));

  rg_status s = rg_table_open(rg_example_table, len, &table);
  write_status("open", s);
  if (s != RG_OK) return 1;
  const size_t n = rg_table_n_loads(&table);
  const size_t need = rg_kernel_state_bytes(&table);
  rg_example_write("table n_loads ");
  write_uint(n);
  rg_example_write(" n_lags ");
  write_uint(rg_table_n_lags(&table));
  rg_example_write(" n_modes ");
  write_uint(rg_table_n_modes(&table));
  rg_example_write(" state_bytes ");
  write_uint(need);
  rg_example_write("\n");
  if (n > MAX_LOADS ||
      need != RG_KERNEL_STATE_BYTES(n, rg_table_n_lags(&table), rg_table_n_modes(&table))) {
    rg_example_write("error: state size disagrees with RG_KERNEL_STATE_BYTES\n");
    return 1;
  }
  write_status("small", rg_kernel_init(&table, (uint8_t *)state_storage, need - 4u, &kernel));
  s = rg_kernel_init(&table, (uint8_t *)state_storage, sizeof state_storage, &kernel);
  write_status("init", s);
  if (s != RG_OK) return 1;

  float loads[MAX_LOADS], w[MAX_LOADS];
  for (size_t i = 0; i < n; ++i) loads[i] = 75e3f;
  s = rg_kernel_prefill(&table, kernel, loads, n);
  write_status("prefill", s);
  if (s != RG_OK) return 1;
  loads[0] = 0.0f / 0.0f; /* NaN */
  write_status("nan", rg_kernel_step(&table, kernel, loads, w, n));
  write_status("shape", rg_kernel_step(&table, kernel, loads, w, n + 1u));

  for (uint32_t k = 0; k < RG_EXAMPLE_STEPS; ++k) {
    for (uint32_t i = 0; i < n; ++i) loads[i] = load_n(k, i);
    s = rg_kernel_step(&table, kernel, loads, w, n);
    if (s != RG_OK) {
      write_status("step", s);
      return 1;
    }
    rg_example_write("w");
    for (size_t i = 0; i < n; ++i) {
      union {
        float f;
        uint32_t bits;
      } pun = {.f = w[i]};
      rg_example_write(" ");
      write_hex32(pun.bits);
    }
    rg_example_write("\n");
  }
  rg_example_write("done ");
  write_uint(rg_kernel_steps(kernel));
  rg_example_write("\n");
  return 0;
}
