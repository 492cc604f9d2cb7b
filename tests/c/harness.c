/*
 * Drives one emitted solver for the tests: commands on stdin, answers on
 * stdout, every double as the 16 hex digits of its bits (exact, and the same
 * text on little- and big-endian machines).
 *
 * Compile with -DMODEL=<prefix> -DMODEL_UPPER=<PREFIX> -DMODEL_HEADER="<prefix>.h",
 * and -DREAL=float for a solver generated in f32: the protocol stays in
 * doubles (an input rounded once to float, an output widened exactly).
 *
 *   N                  -> "N <doubles in the params> <bytes of the workspace>"
 *   B                  -> "B <bound names...>"
 *   D                  -> "D <default params>"
 *   R                  reset the workspace (no answer)
 *   S <k> <params>     solve_iterations(k) -> result line
 *   I <k> <params>     start, k x iterate, finish -> result line
 *   T <rS> <w>         target_state -> "T <xS>"
 *
 * Result line: "X <iterations> <code> <capped> <finite>" then the primal,
 * dual and start residuals, the gap bound, the first input, the inputs, the
 * states, the multipliers, the terminal multipliers and the slacks.
 */
#include <inttypes.h>
#include <stdio.h>
#include <string.h>

#include MODEL_HEADER

#define CAT2(a, b) a##_##b
#define CAT(a, b) CAT2(a, b)
#define API(x) CAT(MODEL, x)
#define DIM(x) CAT(MODEL_UPPER, x)

#ifndef REAL
#define REAL double
#endif
typedef REAL real;

typedef API(workspace) workspace;
typedef API(params) params;
typedef API(status) status;

enum { N_PARAMS = DIM(N_PARAM_VALUES) };

static int read_double(real *x)
{
    uint64_t bits;
    double d;
    if (scanf("%" SCNx64, &bits) != 1) {
        return 0;
    }
    memcpy(&d, &bits, sizeof d);
    *x = (real)d;
    return 1;
}

static void put(real x)
{
    double d = (double)x;
    uint64_t bits;
    memcpy(&bits, &d, sizeof bits);
    printf(" %016" PRIx64, bits);
}

static void put_all(const real *x, size_t n)
{
    for (size_t i = 0; i < n; ++i) {
        put(x[i]);
    }
}

static int read_params(params *p)
{
    real values[N_PARAMS];
    for (size_t i = 0; i < N_PARAMS; ++i) {
        if (!read_double(&values[i])) {
            return 0;
        }
    }
    API(params_from_values)(p, values);
    return 1;
}

static void put_result(const workspace *ws, status s)
{
    real du0[DIM(NU)];
    real du[DIM(HORIZON)][DIM(NU)];
    real x[DIM(HORIZON)][DIM(NX)];
    real nu[DIM(HORIZON)][DIM(NX)];
    real nu_terminal[DIM(N_TERMINAL) + 1];
    real slacks[(DIM(HORIZON) + 1) * DIM(SLACK_WIDTH) + 1];

    API(first_input)(ws, du0);
    API(inputs)(ws, du);
    API(states)(ws, x);
    API(multipliers)(ws, nu);
    API(terminal_multipliers)(ws, nu_terminal);
    API(slacks)(ws, slacks);
    printf("X %u %d %d %d", s.iterations, s.code, s.line_search_capped, s.finite);
    put(s.primal_residual);
    put(s.dual_residual);
    put(s.start_residual);
    put(s.gap_bound);
    put_all(du0, DIM(NU));
    put_all(&du[0][0], sizeof du / sizeof(real));
    put_all(&x[0][0], sizeof x / sizeof(real));
    put_all(&nu[0][0], sizeof nu / sizeof(real));
    put_all(nu_terminal, DIM(N_TERMINAL));
    put_all(slacks, (DIM(HORIZON) + 1) * DIM(SLACK_WIDTH));
    printf("\n");
}

int main(void)
{
    static workspace ws;
    params p;
    char command;
    unsigned int k;

    API(init)(&ws);
    while (scanf(" %c", &command) == 1) {
        switch (command) {
        case 'N':
            printf("N %u %u\n", (unsigned int)N_PARAMS, (unsigned int)sizeof ws);
            break;
        case 'B':
            printf("B");
            for (int i = 0; i < DIM(N_BOUNDS); ++i) {
                printf(" %s", API(bound_name)((unsigned int)i));
            }
            printf("\n");
            break;
        case 'D': {
            real values[N_PARAMS];
            API(default_params)(&p);
            API(params_to_values)(&p, values);
            printf("D");
            put_all(values, N_PARAMS);
            printf("\n");
            break;
        }
        case 'R':
            API(reset)(&ws);
            break;
        case 'S':
            if (scanf("%u", &k) != 1 || !read_params(&p)) {
                fprintf(stderr, "harness: bad S command\n");
                return 2;
            }
            put_result(&ws, API(solve_iterations)(&ws, &p, k));
            break;
        case 'I':
            if (scanf("%u", &k) != 1 || !read_params(&p)) {
                fprintf(stderr, "harness: bad I command\n");
                return 2;
            }
            API(start)(&ws, &p);
            for (unsigned int i = 0; i < k; ++i) {
                API(iterate)(&ws, &p);
            }
            API(finish)(&ws, &p);
            put_result(&ws, API(last_status)(&ws));
            break;
        case 'T': {
            real setpoint[DIM(NY)];
            real w[DIM(NX)];
            real xs[DIM(NX)];
            for (int i = 0; i < DIM(NY); ++i) {
                if (!read_double(&setpoint[i])) {
                    return 2;
                }
            }
            for (int i = 0; i < DIM(NX); ++i) {
                if (!read_double(&w[i])) {
                    return 2;
                }
            }
            API(target_state)(setpoint, w, xs);
            printf("T");
            put_all(xs, DIM(NX));
            printf("\n");
            break;
        }
        default:
            fprintf(stderr, "harness: unknown command %c\n", command);
            return 2;
        }
    }
    return 0;
}
