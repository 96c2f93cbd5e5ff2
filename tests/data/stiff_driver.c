/* stiff_driver.c -- three standard stiff test problems over flnn_sym/csim/bdf.c.
 *
 * Used by tests/test_bdf_stiff.py, which compiles this file with bdf.c into a shared library
 * and compares the states written at the grid times with reference solutions computed
 * independently (SciPy's LSODA and CasADi's CVODES at tolerance 1e-12).
 *
 *   problem 0  Robertson's chemical kinetics, 3 states:
 *              y1' = -k1 y1 + 1e4 y2 y3, y2' = k1 y1 - 1e4 y2 y3 - 3e7 y2^2, y3' = 3e7 y2^2,
 *              k1 = 0.04 * scale
 *   problem 1  van der Pol's oscillator with mu = 1e3, in the time scale t / mu (eps =
 *              1 / mu^2 = 1e-6 * scale): y1' = y2, y2' = ((1 - y1^2) y2 - y1) / eps
 *   problem 2  HIRES (Schaefer's plant-physiology model), 8 states, linear but for the
 *              280 y6 y8 terms (280 * scale)
 *
 * scale = 1 is the problem itself; any other value is a deliberately wrong model. The
 * Jacobians are exact (dense, column-major, as bdf.h asks).
 */
#include "bdf.h"

#include <string.h>

typedef struct {
    int problem, n;
    double scale;
    double *out;   /* samples x n: out[i n + j] = y_j(grid[i]) */
} stiff_model;

static int stiff_rhs(void *model, double t, const double *y, double *dy)
{
    const stiff_model *m = (const stiff_model *)model;
    (void)t;
    if (m->problem == 0) {
        double k1 = 0.04 * m->scale;
        dy[0] = -k1 * y[0] + 1e4 * y[1] * y[2];
        dy[1] = k1 * y[0] - 1e4 * y[1] * y[2] - 3e7 * y[1] * y[1];
        dy[2] = 3e7 * y[1] * y[1];
    } else if (m->problem == 1) {
        double eps = 1e-6 * m->scale;
        dy[0] = y[1];
        dy[1] = ((1.0 - y[0] * y[0]) * y[1] - y[0]) / eps;
    } else if (m->problem == 2) {
        double k = 280.0 * m->scale;
        dy[0] = -1.71 * y[0] + 0.43 * y[1] + 8.32 * y[2] + 0.0007;
        dy[1] = 1.71 * y[0] - 8.75 * y[1];
        dy[2] = -10.03 * y[2] + 0.43 * y[3] + 0.035 * y[4];
        dy[3] = 8.32 * y[1] + 1.71 * y[2] - 1.12 * y[3];
        dy[4] = -1.745 * y[4] + 0.43 * y[5] + 0.43 * y[6];
        dy[5] = -k * y[5] * y[7] + 0.69 * y[3] + 1.71 * y[4] - 0.43 * y[5] + 0.69 * y[6];
        dy[6] = k * y[5] * y[7] - 1.81 * y[6];
        dy[7] = -k * y[5] * y[7] + 1.81 * y[6];
    } else {
        return 1;
    }
    return 0;
}

static int stiff_jac(void *model, double t, const double *y, double *J)
{
    const stiff_model *m = (const stiff_model *)model;
    int n = m->n;
    (void)t;
    memset(J, 0, sizeof(double) * (size_t)n * (size_t)n);
#define AT(i, j) J[(i) + (size_t)n * (j)]
    if (m->problem == 0) {
        double k1 = 0.04 * m->scale;
        AT(0, 0) = -k1;
        AT(0, 1) = 1e4 * y[2];
        AT(0, 2) = 1e4 * y[1];
        AT(1, 0) = k1;
        AT(1, 1) = -1e4 * y[2] - 6e7 * y[1];
        AT(1, 2) = -1e4 * y[1];
        AT(2, 1) = 6e7 * y[1];
    } else if (m->problem == 1) {
        double eps = 1e-6 * m->scale;
        AT(0, 1) = 1.0;
        AT(1, 0) = (-2.0 * y[0] * y[1] - 1.0) / eps;
        AT(1, 1) = (1.0 - y[0] * y[0]) / eps;
    } else if (m->problem == 2) {
        double k = 280.0 * m->scale;
        AT(0, 0) = -1.71;
        AT(0, 1) = 0.43;
        AT(0, 2) = 8.32;
        AT(1, 0) = 1.71;
        AT(1, 1) = -8.75;
        AT(2, 2) = -10.03;
        AT(2, 3) = 0.43;
        AT(2, 4) = 0.035;
        AT(3, 1) = 8.32;
        AT(3, 2) = 1.71;
        AT(3, 3) = -1.12;
        AT(4, 4) = -1.745;
        AT(4, 5) = 0.43;
        AT(4, 6) = 0.43;
        AT(5, 3) = 0.69;
        AT(5, 4) = 1.71;
        AT(5, 5) = -k * y[7] - 0.43;
        AT(5, 6) = 0.69;
        AT(5, 7) = -k * y[5];
        AT(6, 5) = k * y[7];
        AT(6, 6) = -1.81;
        AT(6, 7) = k * y[5];
        AT(7, 5) = -k * y[7];
        AT(7, 6) = 1.81;
        AT(7, 7) = -k * y[5];
    } else {
        return 1;
    }
#undef AT
    return 0;
}

static int stiff_sample(void *model, long index, double t, const double *y)
{
    const stiff_model *m = (const stiff_model *)model;
    (void)t;
    memcpy(m->out + (size_t)index * (size_t)m->n, y, sizeof(double) * (size_t)m->n);
    return 0;
}

/* Integrate problem (n states) from y0 over grid[0 .. samples-1]; the states at the grid
 * times into out (samples x n), the counters of bdf.h into counters. Returns the status. */
int stiff_run(int problem, int n, double scale, double rtol, double atol, long samples,
              const double *grid, const double *y0, double *out, long long *counters)
{
    stiff_model model = {problem, n, scale, out};
    flnn_csim_problem p = {n, stiff_rhs, stiff_jac, stiff_sample, &model, rtol, atol,
                           10000000};
    double reached = 0.0;
    return flnn_csim_bdf_integrate(&p, grid, samples, y0, &reached, counters);
}
