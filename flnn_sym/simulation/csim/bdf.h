/* bdf.h -- a variable-order (1-5), variable-step BDF integrator for stiff ODEs y' = f(t, y).
 *
 * Part of flnn_sym (flnn_sym/csim). The method is the quasi-constant-step family of
 * numerical differentiation formulas of Shampine and Reichelt, "The MATLAB ODE Suite",
 * SIAM J. Sci. Comput. 18 (1997), in backward-difference form, with Newton iterations on
 * (I - c J), dense LU with partial pivoting, a weighted RMS error norm with weights
 * rtol |y| + atol, and output on a given time grid by the formula's own interpolating
 * polynomial. bdf.c has the details; loop.c drives it over the CasADi-generated closed loop.
 *
 * The problem is given by callbacks, so this file knows nothing about the model.
 */
#ifndef FLNN_CSIM_BDF_H
#define FLNN_CSIM_BDF_H

/* Status of a run (flnn_sym/csim/library.py: Status has the same numbers). */
enum flnn_csim_status {
    FLNN_CSIM_OK = 0,             /* every grid sample written */
    FLNN_CSIM_TOO_MANY_STEPS = 1, /* max_steps accepted steps without reaching the end */
    FLNN_CSIM_STEP_TOO_SMALL = 2, /* the step size fell below the round-off limit at t */
    FLNN_CSIM_NEWTON_FAILURE = 3, /* the Newton iteration failed too often in one step */
    FLNN_CSIM_NON_FINITE = 4,     /* the right-hand side or the state became non-finite */
    FLNN_CSIM_STOPPED = 5,        /* the sample callback asked to stop (e.g. divergence) */
    FLNN_CSIM_BAD_INPUT = 6,      /* invalid arguments (sizes, tolerances, grid order) */
    FLNN_CSIM_NO_MEMORY = 7,      /* the work space could not be allocated */
    FLNN_CSIM_MODEL_ERROR = 8     /* a model callback returned an error code */
};

/* Counters of a run, in this order (the Python side reads them as int64[8]). */
enum flnn_csim_counter {
    FLNN_CSIM_STEPS = 0,           /* accepted steps */
    FLNN_CSIM_RHS_CALLS = 1,       /* evaluations of f */
    FLNN_CSIM_JACOBIANS = 2,       /* evaluations of the Jacobian df/dy */
    FLNN_CSIM_LU = 3,              /* LU factorisations of I - c J */
    FLNN_CSIM_ERROR_FAILURES = 4,  /* steps rejected by the local error test */
    FLNN_CSIM_NEWTON_FAILURES = 5, /* steps rejected because Newton did not converge */
    FLNN_CSIM_NEWTON_ITERATIONS = 6,
    FLNN_CSIM_SAMPLES = 7,         /* grid samples written */
    FLNN_CSIM_COUNTERS = 8
};

/* f(t, y) into dy (n values). Returns 0 on success, nonzero on a model error. */
typedef int (*flnn_csim_rhs_fn)(void *model, double t, const double *y, double *dy);

/* df/dy at (t, y) into J, dense n x n column-major (J[i + n j] = d f_i / d y_j). */
typedef int (*flnn_csim_jac_fn)(void *model, double t, const double *y, double *J);

/* Called once per grid sample with its index, time and the state there (the integrator's
 * own buffer: copy what is kept). Returns 0 to go on, nonzero to stop the run with
 * FLNN_CSIM_STOPPED. */
typedef int (*flnn_csim_sample_fn)(void *model, long index, double t, const double *y);

typedef struct {
    int n;                         /* state size, 1 ... FLNN_CSIM_MAX_STATES */
    flnn_csim_rhs_fn rhs;
    flnn_csim_jac_fn jac;
    flnn_csim_sample_fn sample;    /* required */
    void *model;                   /* handed to the callbacks */
    double rtol, atol;             /* local error weights: rtol |y_i| + atol */
    long max_steps;                /* accepted steps over the whole run */
} flnn_csim_problem;

#define FLNN_CSIM_MAX_STATES 256

/* Integrate from grid[0] (state y0) over the increasing grid[0 .. samples-1], handing the
 * state at each grid[i] to problem->sample (grid[0]: y0). On return *t_reached is the last
 * time the integration reached and counters[] holds the flnn_csim_counter values;
 * counters[FLNN_CSIM_SAMPLES] samples were handed over. */
int flnn_csim_bdf_integrate(const flnn_csim_problem *problem, const double *grid,
                            long samples, const double *y0, double *t_reached,
                            long long *counters);

#endif
