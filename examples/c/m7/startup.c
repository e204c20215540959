/* Bare-metal start of the example on QEMU mps2-an500 (Cortex-M7): vector
 * table, FPU on, .data copied and .bss zeroed, output and exit over ARM
 * semihosting. No C library. */
#include <stdint.h>

#include "../example.h"

extern uint32_t _stack_top, _sidata, _sdata, _edata, _sbss, _ebss;

/* ARM semihosting call (QEMU -semihosting-config enable=on). */
static uintptr_t semihost(uintptr_t op, const void *arg) {
  register uintptr_t r0 __asm__("r0") = op;
  register const void *r1 __asm__("r1") = arg;
  __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

/* Standard output: SYS_OPEN of ":tt" for writing (mode 4), then SYS_WRITE
 * (SYS_WRITE0 would go to QEMU's semihosting console, its stderr). */
void rg_example_write(const char *s) {
  static uintptr_t handle = (uintptr_t)-1;
  if (handle == (uintptr_t)-1) {
    const uintptr_t open_args[3] = {(uintptr_t)":tt", 4u, 3u};
    handle = semihost(0x01u /* SYS_OPEN */, open_args);
  }
  uintptr_t len = 0;
  while (s[len] != '\0') ++len;
  const uintptr_t write_args[3] = {handle, (uintptr_t)s, len};
  (void)semihost(0x05u /* SYS_WRITE */, write_args);
}

static void __attribute__((noreturn)) semihost_exit(int code) {
  /* SYS_EXIT: ADP_Stopped_ApplicationExit is exit status 0 in QEMU,
   * ADP_Stopped_RunTimeErrorUnknown status 1. */
  (void)semihost(0x18u, (const void *)(uintptr_t)(code == 0 ? 0x20026u : 0x20023u));
  for (;;) {
  }
}

static void fault(void) {
  rg_example_write("fault\n");
  semihost_exit(1);
}

void reset(void) {
  /* Full access to CP10/CP11 (the FPU) before any floating-point instruction. */
  *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;
  __asm__ volatile("dsb\n\tisb" ::: "memory");
  for (uint32_t *src = &_sidata, *dst = &_sdata; dst < &_edata;) *dst++ = *src++;
  for (uint32_t *dst = &_sbss; dst < &_ebss;) *dst++ = 0u;
  semihost_exit(rg_example_run());
}

/* Initial stack pointer, reset, then NMI, HardFault, MemManage, BusFault, UsageFault. */
__attribute__((section(".vectors"), used)) static const void *const vectors[8] = {
    &_stack_top, (const void *)reset, (const void *)fault, (const void *)fault,
    (const void *)fault, (const void *)fault, (const void *)fault, (const void *)fault,
};
