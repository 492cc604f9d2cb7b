/*
 * The C tests' harness (tests/c/harness.c: commands in, exact hex answers
 * out) on a bare-metal Cortex-M4F under qemu, reading its commands from a
 * host file through semihosting, plus a counting mode.
 *
 *   qemu-system-arm -M mps2-an386 -icount shift=0 -kernel prog.elf \
 *       -semihosting-config enable=on,target=native,arg=prog,arg=FILE[,arg=count]
 *
 * Without `count`: FILE holds the harness's commands, the answers are the
 * harness's (compared with the host's build). With `count`: FILE holds `R`
 * and `S <k> <params>` lines; each solve prints `C <ticks>`, the SysTick
 * ticks inside `<model>_solve_iterations` alone, and `K` prints
 * `K <ticks>` for a loop of exactly 2 000 000 instructions (the
 * calibration: 50 000 ticks when one tick is 40 instructions).
 */
#define main harness_main
#include "../c/harness.c"
#undef main

#include <stdlib.h>

#include "m4f_clock.h"

/* `subs; bne` n times: 2 n instructions (the last bne falls through). */
static void two_instruction_loop(uint32_t n)
{
    __asm__ volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
}

static int count(void)
{
    static workspace ws;
    params p;
    char command;
    unsigned int k;

    API(init)(&ws);
    m4f_clock_start();
    while (scanf(" %c", &command) == 1) {
        switch (command) {
        case 'R':
            API(reset)(&ws);
            break;
        case 'S': {
            if (scanf("%u", &k) != 1 || !read_params(&p)) {
                fprintf(stderr, "m4f: bad S command\n");
                return 2;
            }
            uint64_t before = m4f_clock_ticks();
            status s = API(solve_iterations)(&ws, &p, k);
            uint64_t after = m4f_clock_ticks();
            printf("C %llu %d\n", (unsigned long long)(after - before), s.code);
            break;
        }
        case 'K': {
            uint64_t before = m4f_clock_ticks();
            two_instruction_loop(1000000u);
            uint64_t after = m4f_clock_ticks();
            printf("K %llu\n", (unsigned long long)(after - before));
            break;
        }
        default:
            fprintf(stderr, "m4f: unknown command %c\n", command);
            return 2;
        }
    }
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 2 || argc > 3) {
        fprintf(stderr, "usage: prog FILE [count]\n");
        return 2;
    }
    if (freopen(argv[1], "r", stdin) == NULL) {
        fprintf(stderr, "m4f: cannot open %s\n", argv[1]);
        return 2;
    }
    if (argc == 3) {
        if (strcmp(argv[2], "count") != 0) {
            fprintf(stderr, "m4f: unknown mode %s\n", argv[2]);
            return 2;
        }
        return count();
    }
    return harness_main();
}
