/* The SysTick as an instruction counter under qemu -icount shift=0 (see startup.c). */
#ifndef M4F_CLOCK_H
#define M4F_CLOCK_H
#include <stdint.h>

/* Instructions per SysTick tick: 1 ns per instruction, 25 MHz SysTick. */
#define M4F_INSTRUCTIONS_PER_TICK 40u

void m4f_clock_start(void);
uint64_t m4f_clock_ticks(void);

#endif
