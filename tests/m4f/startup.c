/*
 * Start-up for the Cortex-M4F under qemu (mps2-an386): the vector table,
 * a reset handler that enables the FPU before any float instruction and
 * then calls newlib's _start (rdimon crt0: stack, .bss, semihosting argv,
 * main, exit), and the SysTick clock that counts instructions.
 *
 * With `-icount shift=0` qemu advances its virtual clock by 1 ns per
 * instruction, and the SysTick, clocked from the processor clock (25 MHz on
 * mps2-an386), ticks once every 40 ns: one tick is 40 instructions. The tick
 * counter is 24 bits wide, so the wrap interrupt extends it to 64 bits.
 */
#include <stdint.h>

#include "m4f_clock.h"

extern void _start(void);
/* The top of RAM (link.ld), declared as a function only so that it fits the
 * table's element type: ISO C has no conversion from an object pointer. */
extern void __stack(void);

void reset_handler(void);
void default_handler(void);
void systick_handler(void);

#define REG(address) (*(volatile uint32_t *)(address))
#define CPACR REG(0xE000ED88u)
#define SYST_CSR REG(0xE000E010u)
#define SYST_RVR REG(0xE000E014u)
#define SYST_CVR REG(0xE000E018u)

/* Cortex-M vector table: initial stack pointer, then the exception handlers
 * (reset, NMI, hard fault, ..., SysTick at entry 15). */
__attribute__((section(".isr_vector"), used)) static void (*const vectors[16])(void) = {
    __stack,
    reset_handler,
    default_handler, /* NMI */
    default_handler, /* hard fault */
    default_handler, /* memory management */
    default_handler, /* bus fault */
    default_handler, /* usage fault */
    0,
    0,
    0,
    0,
    default_handler, /* SVCall */
    default_handler, /* debug monitor */
    0,
    default_handler, /* PendSV */
    systick_handler,
};

void reset_handler(void)
{
    /* CP10 and CP11 (the FPU) full access: CPACR bits 20-23. */
    CPACR |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    _start();
    for (;;) {
    }
}

/* A semihosting call: operation in r0, argument in r1, `bkpt 0xab`. */
static void semihosting(uint32_t operation, uint32_t argument)
{
    register uint32_t r0 __asm__("r0") = operation;
    register uint32_t r1 __asm__("r1") = argument;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
}

/* A fault: report it (SYS_WRITE0) and stop qemu with a failure (SYS_EXIT,
 * ADP_Stopped_InternalError: on AArch32 the reason itself, not a block)
 * instead of hanging. */
void default_handler(void)
{
    static const char message[] = "m4f: unexpected exception (fault)\n";
    semihosting(0x04u, (uint32_t)(uintptr_t)message);
    semihosting(0x18u, 0x20024u);
    for (;;) {
    }
}

static volatile uint32_t wraps;

void systick_handler(void)
{
    wraps = wraps + 1u;
}

void m4f_clock_start(void)
{
    SYST_CSR = 0;
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0;
    wraps = 0;
    /* enabled, wrap interrupt, processor clock */
    SYST_CSR = 7u;
    /* Writing CVR cleared it to 0; the next tick reloads it without a wrap
     * interrupt. Count from that reload on. */
    while (SYST_CVR == 0u) {
    }
}

uint64_t m4f_clock_ticks(void)
{
    uint32_t before, value, after;
    do {
        before = wraps;
        value = SYST_CVR;
        after = wraps;
    } while (before != after);
    /* The counter counts down from the reload value. */
    return (uint64_t)before * 0x1000000u + (0xFFFFFFu - value);
}
