/* loop.c -- one closed-loop run of flnn_sym over the BDF integrator of bdf.c.
 *
 * Part of flnn_sym (flnn_sym/csim). Compiled together with bdf.c and the files CasADi
 * generates from the closed loop (flnn_sym/csim/build.py), which define
 *
 *   flnn_csim_rhs(t, x, p, d, k)     -> dx         the right-hand side  (flnn_csim_model.c)
 *   flnn_csim_outputs(t, x, p, d, k) -> [e; de; tau; u_c; f_hat; f; phi; tau_d]   (same)
 *   flnn_csim_jac(t, x, p, d, k)     -> d dx / dx  its Jacobian, dense, column-major
 *                                                                       (flnn_csim_jacobian.c)
 *
 * over the integrator's state x (the loop's state s in another order: build.py's
 * state_order), with the arm p, the disturbance amplitudes d and the design constants k as
 * run-time inputs, so one compiled library serves every design, arm and disturbance. The entry
 * flnn_csim_simulate integrates one run over a grid and, when asked, evaluates the outputs
 * at every sample and stops at the first sample where ||[e; de]|| exceeds x_max. It keeps
 * no state between calls (the work space is allocated per call), so runs may go in
 * parallel threads.
 */
#include "bdf.h"
#include "flnn_csim_jacobian.h"
#include "flnn_csim_model.h"

#include <math.h>
#include <stddef.h>
#include <stdlib.h>

#define LOOP_INPUTS 5    /* t, s, p, d, k */

#if flnn_csim_rhs_SZ_ARG < LOOP_INPUTS || flnn_csim_jac_SZ_ARG < LOOP_INPUTS || \
    flnn_csim_outputs_SZ_ARG < LOOP_INPUTS
#error "the generated functions must take the five inputs (t, s, p, d, k)"
#endif

typedef struct {
    const double *p, *d, *k;
    const int *order;     /* x[i] = s[order[i]] */
    long samples;
    double *states;       /* n x samples: states[j samples + i] = s_j(grid[i]) */
    double *outputs;      /* n_out x samples likewise, or NULL */
    double *scratch;      /* n_out: the outputs of one sample */
    double x_max;
    int non_finite;       /* a sample's state was not finite */
    int model_error;      /* the outputs function returned an error */
} loop_model;

/* Call a generated function fn(t, y, p, d, k) -> out with work arrays of its own sizes. */
#define LOOP_CALL(fn, m, t, y, out)                                                   \
    do {                                                                              \
        const casadi_real *arg_[fn##_SZ_ARG];                                         \
        casadi_real *res_[fn##_SZ_RES];                                               \
        casadi_int iw_[fn##_SZ_IW + 1];                                               \
        casadi_real w_[fn##_SZ_W + 1];                                                \
        double t_ = (t);                                                              \
        arg_[0] = &t_;                                                                \
        arg_[1] = (y);                                                                \
        arg_[2] = (m)->p;                                                             \
        arg_[3] = (m)->d;                                                             \
        arg_[4] = (m)->k;                                                             \
        res_[0] = (out);                                                              \
        return fn(arg_, res_, iw_, w_, 0);                                            \
    } while (0)

static int loop_rhs(void *model, double t, const double *y, double *dy)
{
    const loop_model *m = (const loop_model *)model;
    LOOP_CALL(flnn_csim_rhs, m, t, y, dy);
}

static int loop_jac(void *model, double t, const double *y, double *J)
{
    const loop_model *m = (const loop_model *)model;
    LOOP_CALL(flnn_csim_jac, m, t, y, J);
}

static int loop_outputs(const loop_model *m, double t, const double *y, double *out)
{
    LOOP_CALL(flnn_csim_outputs, m, t, y, out);
}

static long long numel(const casadi_int *sparsity)
{
    return (long long)sparsity[0] * (long long)sparsity[1];
}

/* Sizes of the inputs and of the outputs vector: state, p, d, k, outputs. */
void flnn_csim_sizes(long long *sizes)
{
    for (int i = 0; i < 4; ++i) {
        sizes[i] = numel(flnn_csim_rhs_sparsity_in(i + 1));
    }
    sizes[4] = numel(flnn_csim_outputs_sparsity_out(0));
}

static int loop_sample(void *model, long index, double t, const double *y)
{
    loop_model *m = (loop_model *)model;
    long long n = numel(flnn_csim_rhs_sparsity_in(1));
    for (long long i = 0; i < n; ++i) {
        if (!isfinite(y[i])) {
            m->non_finite = 1;
            return 1;
        }
    }
    for (long long i = 0; i < n; ++i) {
        m->states[(size_t)m->order[i] * (size_t)m->samples + (size_t)index] = y[i];
    }
    if (m->outputs == NULL) {
        return 0;
    }
    if (loop_outputs(m, t, y, m->scratch) != 0) {
        m->model_error = 1;
        return 1;
    }
    long long n_out = numel(flnn_csim_outputs_sparsity_out(0));
    for (long long r = 0; r < n_out; ++r) {
        m->outputs[(size_t)r * (size_t)m->samples + (size_t)index] = m->scratch[r];
    }
    const double *x = m->scratch;       /* [e; de] lead the outputs */
    double x_norm = sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3]);
    return !(x_norm <= m->x_max);
}

/* NaN in the samples first ... samples-1 of an n x samples block. */
static void fill_nan(double *block, long long rows, long samples, long first)
{
    for (long long r = 0; r < rows; ++r) {
        for (long i = first; i < samples; ++i) {
            block[(size_t)r * (size_t)samples + (size_t)i] = NAN;
        }
    }
}

/* Integrate s' = rhs(t, s, p, d, k) from s(grid[0]) = s0 over grid[0 .. samples-1].
 *
 * s0       the loop's initial state (its own order; order[] maps it to the integrator's)
 * states   n x samples: states[j samples + i] = s_j(grid[i]), NaN after the last good sample
 * outputs  n_out x samples likewise, or NULL: the outputs at each sample; then a sample with
 *          ||[e; de]|| > x_max (or not a number) ends the run with FLNN_CSIM_STOPPED (that
 *          sample is kept)
 * Returns the status of bdf.h (FLNN_CSIM_NON_FINITE also for a non-finite sample state);
 * *t_reached and counters[FLNN_CSIM_COUNTERS] as flnn_csim_bdf_integrate. */
int flnn_csim_simulate(long samples, const double *grid, const double *s0, const double *p,
                       const double *d, const double *k, double rtol, double atol,
                       long max_steps, double x_max, const int *order, double *states,
                       double *outputs, double *t_reached, long long *counters)
{
    long long n = numel(flnn_csim_rhs_sparsity_in(1));
    long long n_out = numel(flnn_csim_outputs_sparsity_out(0));
    double *x0 = malloc(sizeof(double) * (size_t)(n + n_out));
    if (x0 == NULL) {
        return FLNN_CSIM_NO_MEMORY;
    }
    for (long long i = 0; i < n; ++i) {
        x0[i] = s0[order[i]];
    }
    loop_model model = {p, d, k, order, samples, states, outputs, x0 + n, x_max, 0, 0};
    flnn_csim_problem problem;
    problem.n = (int)n;
    problem.rhs = loop_rhs;
    problem.jac = loop_jac;
    problem.sample = loop_sample;
    problem.model = &model;
    problem.rtol = rtol;
    problem.atol = atol;
    problem.max_steps = max_steps;
    int status = flnn_csim_bdf_integrate(&problem, grid, samples, x0, t_reached, counters);
    free(x0);
    if (status == FLNN_CSIM_STOPPED && model.non_finite) {
        status = FLNN_CSIM_NON_FINITE;
        counters[FLNN_CSIM_SAMPLES] -= 1;    /* the non-finite sample is not a good one */
    } else if (status == FLNN_CSIM_STOPPED && model.model_error) {
        status = FLNN_CSIM_MODEL_ERROR;
        counters[FLNN_CSIM_SAMPLES] -= 1;
    }
    long good = status == FLNN_CSIM_BAD_INPUT ? 0 : (long)counters[FLNN_CSIM_SAMPLES];
    fill_nan(states, n, samples, good);
    if (outputs != NULL) {
        fill_nan(outputs, n_out, samples, good);
    }
    return status;
}
