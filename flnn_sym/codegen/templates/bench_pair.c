/* bench_pair.c -- ${p}_torque + ${p}_step against the same job written by hand (hand.c),
 * interleaved; each is its own object, as a control program links a controller.
 *
 * usage: bench_pair CALLS PAIRS [library|hand]
 * Without a third argument: PAIRS pairs of timed runs of CALLS steps, the library's run and
 * the hand-written law's back to back (their order alternates), one line per pair:
 * "pair LIBRARY_NS HAND_NS" (ns per step), so that a change of the machine's load hits both
 * runs of a pair alike. With "library" or "hand": only that law, PAIRS runs (for callgrind).
 * Every run starts from the initial state and walks the same inputs, so the runs of one law
 * compute the same numbers; their torque sums are printed for the comparison of the two.
 * The library and the hand code may be the float ones (the inputs are then the table rounded
 * to float); both get the same inputs and return their statuses, OR-ed together.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "${p}.h"
#include "hand.h"

#define SETS ${sets}
#define H ${h}
${lib_inputs}
${delta0}

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);   /* not the time other processes take */
    return 1e9 * (double)ts.tv_sec + (double)ts.tv_nsec;
}

static double run_library(long calls, double *checksum, int *status)
{
    ${p}_real tau[2];
    double sum = 0.0, start, stop;
    long i;
    ${p}_state s;
    ${p}_init(&s, ${cid});
    start = now_ns();
    for (i = 0; i < calls; ++i) {
        const ${p}_real *x = lib_inputs + 10 * (i % SETS);
        *status |= (int)${p}_torque(&s, (${p}_real)((double)i * H), x, x + 2, x + 4, x + 6, x + 8,
                                    tau);
        *status |= (int)${p}_step(&s, H);
        sum += tau[0] + tau[1];
    }
    stop = now_ns();
    *checksum = sum;
    return (stop - start) / (double)calls;
}

static double run_hand(long calls, double *checksum, int *status)
{
    ${p}_real tau[2];
    double sum = 0.0, start, stop;
    long i;
    hand_state s;
    hand_init(&s, hand_delta0);
    start = now_ns();
    for (i = 0; i < calls; ++i) {
        const ${p}_real *x = lib_inputs + 10 * (i % SETS);
        *status |= (int)hand_torque(&s, (${p}_real)((double)i * H), x, x + 2, x + 4, x + 6,
                                    x + 8, tau);
        *status |= (int)hand_step(&s, H);
        sum += tau[0] + tau[1];
    }
    stop = now_ns();
    *checksum = sum;
    return (stop - start) / (double)calls;
}

int main(int argc, char **argv)
{
    long calls;
    int pairs, r, status = 0, only = 0;
    double lib_sum = 0.0, hand_sum = 0.0;
    if (argc != 3 && argc != 4) {
        fprintf(stderr, "usage: %s CALLS PAIRS [library|hand]\n", argv[0]);
        return 2;
    }
    calls = atol(argv[1]);
    pairs = atoi(argv[2]);
    if (argc == 4) only = strcmp(argv[3], "library") == 0 ? 1 : strcmp(argv[3], "hand") == 0 ? 2 : -1;
    if (calls < 1 || pairs < 1 || only < 0) {
        fprintf(stderr, "%s: CALLS and PAIRS must be >= 1, the law library or hand\n", argv[0]);
        return 2;
    }
    for (r = 0; r < pairs; ++r) {
        double lib_ns, hand_ns;
        if (only == 1) {
            run_library(calls, &lib_sum, &status);
        } else if (only == 2) {
            run_hand(calls, &hand_sum, &status);
        } else if (r % 2 == 0) {
            lib_ns = run_library(calls, &lib_sum, &status);
            hand_ns = run_hand(calls, &hand_sum, &status);
            printf("pair %.6f %.6f\n", lib_ns, hand_ns);
        } else {
            hand_ns = run_hand(calls, &hand_sum, &status);
            lib_ns = run_library(calls, &lib_sum, &status);
            printf("pair %.6f %.6f\n", lib_ns, hand_ns);
        }
    }
    printf("checksum_library %.17g\nchecksum_hand %.17g\nstatus %d\n", lib_sum, hand_sum, status);
    return status == 0 ? 0 : 1;
}
