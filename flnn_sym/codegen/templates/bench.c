/* bench.c -- times ${p}_torque + ${p}_step (one controller step). */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "${p}.h"

#define SETS ${sets}
#define H ${h}
${inputs}

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e9 * (double)ts.tv_sec + (double)ts.tv_nsec;
}

int main(int argc, char **argv)
{
    long calls, i;
    int repeats, r, status = 0;
    double tau[2], checksum = 0.0;
    ${p}_state s;
    if (argc != 3) {
        fprintf(stderr, "usage: %s CALLS REPEATS\n", argv[0]);
        return 2;
    }
    calls = atol(argv[1]);
    repeats = atoi(argv[2]);
    for (r = 0; r < repeats; ++r) {
        double start, stop;
        ${p}_init(&s, ${cid});
        start = now_ns();
        for (i = 0; i < calls; ++i) {
            const double *x = bench_inputs + 10 * (i % SETS);
            status |= ${p}_torque(&s, (double)i * H, x, x + 2, x + 4, x + 6, x + 8, tau);
            status |= ${p}_step(&s, H);
            checksum += tau[0] + tau[1];
        }
        stop = now_ns();
        printf("ns_per_step %.6f\n", (stop - start) / (double)calls);
    }
    printf("checksum %.17g\nstatus %d\n", checksum, status);
    return status == 0 ? 0 : 1;
}
