/* Bare-metal start-up for the Cortex-M3 of QEMU's mps2-an385 (and, with another memory map, the
 * Arduino Due's SAM3X8E): the vector table at address 0 (initial stack pointer, reset handler), .data
 * copied from flash, .bss cleared, then newlib's _start (rdimon: semihosting sets up stdio and the heap
 * from __end__, calls main, and hands its return value to QEMU as the exit status). */
#include <stdint.h>

extern uint32_t __data_load__, __data_start__, __data_end__, __bss_start__, __bss_end__, __stack_top__;
extern void _start(void);

void reset_handler(void) {
  const uint32_t* src = &__data_load__;
  for (uint32_t* dst = &__data_start__; dst < &__data_end__;) *dst++ = *src++;
  for (uint32_t* dst = &__bss_start__; dst < &__bss_end__;) *dst++ = 0;
  _start();
  for (;;) {
  }
}

/* Any fault: report through semihosting's angel_SWIreason_ReportException (0x18) with
 * ADP_Stopped_InternalError, so QEMU exits non-zero instead of hanging. */
void fault_handler(void) {
  register uint32_t r0 __asm__("r0") = 0x18;
  register uint32_t r1 __asm__("r1") = 0x20024;
  __asm__ volatile("bkpt 0xab" : : "r"(r0), "r"(r1));
  for (;;) {
  }
}

__attribute__((section(".vectors"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(&__stack_top__), reset_handler, fault_handler, fault_handler, fault_handler,
    fault_handler, fault_handler, 0, 0, 0, 0, fault_handler, fault_handler, 0, fault_handler, fault_handler};
