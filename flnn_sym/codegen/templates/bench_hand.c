/* bench_hand.c -- times the hand-written law of hand.c exactly as bench.c times the library. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "hand.c"

#define SETS ${sets}
#define H ${h}
${inputs}
${delta0}

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e9 * (double)ts.tv_sec + (double)ts.tv_nsec;
}

int main(int argc, char **argv)
{
    long calls, i;
    int repeats, r;
    double tau[2], checksum = 0.0;
    hand_state s;
    if (argc != 3) {
        fprintf(stderr, "usage: %s CALLS REPEATS\n", argv[0]);
        return 2;
    }
    calls = atol(argv[1]);
    repeats = atoi(argv[2]);
    for (r = 0; r < repeats; ++r) {
        double start, stop;
        hand_init(&s, hand_delta0);
        start = now_ns();
        for (i = 0; i < calls; ++i) {
            const double *x = bench_inputs + 10 * (i % SETS);
            hand_torque(&s, x, x + 2, x + 4, x + 6, x + 8, tau);
            hand_step(&s, H);
            checksum += tau[0] + tau[1];
        }
        stop = now_ns();
        printf("ns_per_step %.6f\n", (stop - start) / (double)calls);
    }
    printf("checksum %.17g\nstatus 0\n", checksum);
    return 0;
}
