/* bdf.c -- variable-order (1-5), variable-step BDF integrator (flnn_sym/csim).
 *
 * Written for flnn_sym from the published method; no code of another integrator is used.
 *
 * Method: the numerical differentiation formulas (NDF) of order k = 1 ... 5 in the
 * quasi-constant-step, backward-difference form of L. F. Shampine and M. W. Reichelt,
 * "The MATLAB ODE Suite", SIAM J. Sci. Comput. 18(1), 1997, pp. 1-22 (Section 2). The
 * formula of order k is
 *
 *     sum_{j=1..k} gamma_j nabla^j y_{n+1} - kappa_k gamma_k (y_{n+1} - y0_{n+1})
 *         = h f(t_{n+1}, y_{n+1}),        gamma_j = sum_{i=1..j} 1/i,
 *
 * where y0_{n+1} = sum_{j=0..k} nabla^j y_n is the predictor and nabla^j the backward
 * differences on the equally spaced points t_n, t_n - h, ...; kappa_k = 0 is the BDF of
 * order k, the kappa of the paper's Table 1 (order 5: 0, i.e. BDF5) trade a little
 * stability for accuracy. With the correction d = y_{n+1} - y0_{n+1} the formula reads
 *
 *     d = c f(t_{n+1}, y0 + d) - psi,   c = h / alpha_k,   alpha_k = (1 - kappa_k) gamma_k,
 *     psi = (1 / alpha_k) sum_{j=1..k} gamma_j nabla^j y_n,
 *
 * solved by a simplified Newton iteration (I - c J) delta = c f - psi - d with a Jacobian J
 * that is kept over many steps and re-evaluated when Newton fails to converge, or after a
 * step whose iteration converged slowly (more than two iterations, or a contraction rate
 * above SLOW_RATE: J has aged); the LU factors of I - c' J are kept while J is unchanged
 * and c is within STALE_C of c' (the step size changes only now and then: "quasi-constant",
 * and a small change keeps the factors, as CVODE does). The iteration
 * stops when its estimated remaining error (from the contraction rate, carried over from
 * the last steps while the LU is the same) is below NEWTON_COEFFICIENT of the local error
 * tolerance. The state is handed to the caller at each grid time (the sample callback),
 * which may stop the run. The local error is
 * err_k = (kappa_k gamma_k + 1/(k+1)) d in the weighted RMS norm
 * ||v|| = sqrt(mean((v_i / (rtol |y_i| + atol))^2)); a step is accepted when ||err_k|| <= 1.
 * After k+1 steps of equal size the next step size and order are chosen from the error
 * estimates of orders k-1, k and k+1 (the last two from the differences); an increase by
 * less than KEEP_FACTOR is not made (it would cost an LU for little). A step size change
 * by a factor r rescales the differences by the matrix of the paper's Section 2.3
 * (interpolation at t_n - r h j). Output at the grid times comes from the interpolating
 * polynomial of the differences (Newton's backward formula), so the steps are not cut at
 * the grid points; only the last step is cut to end at the last grid time.
 *
 * Linear algebra: dense LU with partial pivoting (rows swapped whole); the loops skip the
 * exact zeros at the ends of each column, which changes no result but makes a matrix whose
 * fast (nearly decoupled) unknowns come first cheap to factor and solve.
 *
 * Failures: after a Newton failure J is re-evaluated at the predictor of the retried step
 * (as CVODE does); the step is retried at the same size when J was stale, else (and after a
 * non-finite f) at a quarter of it (NEWTON_FAILURE_FACTOR). The quarter matters where f is
 * nearly discontinuous: with a small nu the robustifying term of the controller is a
 * saturation of width about nu, whose Jacobian inside the layer is of order 1/nu; the state
 * an error test accepts can lie outside that layer, where Newton oscillates across it for
 * any step h with h |J| >> 1, so the step must shrink by many decades within one step
 * (MAX_NEWTON_FAILURES quarterings span 4^20 = 1e12) before it grows again (MAX_FACTOR per
 * step). An error-test failure
 * shrinks the step by the estimate (between MIN_FACTOR and 0.9 times), at order k-1 when
 * that estimate allows a larger step (at a kink of f, say). The run ends with a
 * status when the step falls below ten round-off units of t, when one step fails to
 * converge MAX_NEWTON_FAILURES times, or after max_steps accepted steps.
 *
 * Compiles with -std=c99 -O2 -Wall -Wextra -Werror (gcc and clang). Not for -ffast-math: the
 * finiteness tests need IEEE arithmetic.
 */
#include "bdf.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#if defined(__FAST_MATH__)
#error "bdf.c needs IEEE arithmetic (isfinite, NaN tests): do not compile it with -ffast-math"
#endif

#define MAX_ORDER 5
#define ROWS (MAX_ORDER + 3)        /* differences 0 ... k+2 are kept */
#define NEWTON_MAX_ITERATIONS 4
#define MAX_NEWTON_FAILURES 20      /* in one step */
#define NEWTON_FAILURE_FACTOR 0.25  /* step factor after a Newton failure with a fresh J */
#define MIN_FACTOR 0.2              /* smallest step factor after an error-test failure */
#define MAX_FACTOR 10.0             /* largest step factor */
#define KEEP_FACTOR 1.1             /* a step increase below this is not worth an LU */
#define NEWTON_COEFFICIENT 0.01     /* Newton error allowed, as a fraction of the local one */
#define STALE_C 0.2                 /* the LU of I - c' J serves while |c / c' - 1| <= this */
#define SLOW_RATE 0.03             /* a slower Newton contraction asks for a new J */

/* kappa_k of Shampine and Reichelt's Table 1 (index = order; index 0 unused). */
static const double KAPPA[MAX_ORDER + 1] = {0.0, -0.1850, -1.0 / 9.0, -0.0823, -0.0415, 0.0};

/* ------------------------------------------------------------------------------------ */
/* Dense LU with partial pivoting                                                        */

/* y[lo .. hi-1] += a * x[lo .. hi-1], two at a time: independent pairs, which compilers
 * turn into SIMD at -O2 (a plain loop of unknown length they leave scalar). */
static inline void add_scaled(int lo, int hi, double a, const double *restrict x,
                              double *restrict y)
{
    int i = lo;
    for (; i + 1 < hi; i += 2) {
        double y0 = y[i] + a * x[i], y1 = y[i + 1] + a * x[i + 1];
        y[i] = y0;
        y[i + 1] = y1;
    }
    if (i < hi) {
        y[i] += a * x[i];
    }
}

typedef struct {
    int n;
    double *a;         /* n x n column-major: L (unit, below the diagonal) and U */
    int *pivot;        /* row k was swapped with row pivot[k] at step k */
    double *inverse;   /* 1 / U[k][k] */
    int *lower_first;  /* column j of L is zero outside rows lower_first[j] ... lower_last[j] */
    int *lower_last;
    int *upper_first;  /* column j of U is zero above row upper_first[j] */
} lu_factors;

/* Widen the spans of the columns of L before step k for the row swap k <-> p of step k
 * (it moves their entries in rows k and p; both lie below those columns' diagonals). */
static void widen_spans(lu_factors *f, int k, int p)
{
    for (int j = 0; j < k; ++j) {
        if (f->lower_first[j] <= f->lower_last[j]) {
            int inside_k = k >= f->lower_first[j] && k <= f->lower_last[j];
            int inside_p = p >= f->lower_first[j] && p <= f->lower_last[j];
            if (inside_k || inside_p) {
                f->lower_first[j] = k < f->lower_first[j] ? k : f->lower_first[j];
                f->lower_last[j] = p > f->lower_last[j] ? p : f->lower_last[j];
            }
        }
    }
}

/* In-place LU with partial pivoting of f->a, as LAPACK's dgetf2 (rows swapped whole), and
 * the spans of the factors' nonzeros (a superset of them). Returns 1 when a pivot is zero
 * or not finite. */
static int lu_factor(lu_factors *f)
{
    int n = f->n;
    double *a = f->a;
    for (int j = 0; j < n; ++j) {
        f->upper_first[j] = j;
    }
    for (int k = 0; k < n; ++k) {
        double *restrict col = a + (size_t)k * n;
        int p = k, first = n, last = k;
        double largest = 0.0;
        for (int i = k; i < n; ++i) {      /* pivot, and the span of the nonzeros */
            double v = fabs(col[i]);
            if (v != 0.0) {
                first = i < first ? i : first;
                last = i;
                if (v > largest) {
                    largest = v;
                    p = i;
                }
            }
        }
        f->pivot[k] = p;
        if (!(largest > 0.0) || !isfinite(largest)) {
            return 1;
        }
        if (p != k) {
            for (int j = 0; j < n; ++j) {
                double t = a[k + (size_t)j * n];
                a[k + (size_t)j * n] = a[p + (size_t)j * n];
                a[p + (size_t)j * n] = t;
            }
            widen_spans(f, k, p);
        }
        f->inverse[k] = 1.0 / col[k];
        first = first > k + 1 ? first : k + 1;   /* rows below k: inside [first, last] */
        f->lower_first[k] = first;
        f->lower_last[k] = last;
        for (int i = first; i <= last; ++i) {
            col[i] *= f->inverse[k];
        }
        for (int j = k + 1; j < n; ++j) {
            double *restrict cj = a + (size_t)j * n;
            if (cj[k] != 0.0) {               /* U[k][j]: row k is final now */
                f->upper_first[j] = k < f->upper_first[j] ? k : f->upper_first[j];
                if (first <= last) {
                    add_scaled(first, last + 1, -cj[k], col, cj);
                }
            }
        }
    }
    return 0;
}

/* Solve (LU) x = b in place (b becomes x). */
static void lu_solve(const lu_factors *f, double *restrict b)
{
    int n = f->n;
    const double *lu = f->a;
    for (int k = 0; k < n; ++k) {
        int p = f->pivot[k];
        if (p != k) {
            double t = b[k];
            b[k] = b[p];
            b[p] = t;
        }
    }
    for (int j = 0; j < n; ++j) {
        add_scaled(f->lower_first[j], f->lower_last[j] + 1, -b[j], lu + (size_t)j * n, b);
    }
    for (int j = n - 1; j >= 0; --j) {
        b[j] *= f->inverse[j];
        add_scaled(f->upper_first[j], j, -b[j], lu + (size_t)j * n, b);
    }
}

/* ------------------------------------------------------------------------------------ */
/* The integrator                                                                        */

typedef struct {
    int n;
    const flnn_csim_problem *problem;
    long long *count;
    double gamma[MAX_ORDER + 2];    /* gamma_k, k = 0 ... MAX_ORDER + 1 */
    double alpha[MAX_ORDER + 2];    /* (1 - kappa_k) gamma_k */
    double error_const[MAX_ORDER + 2];
    /* unit[k][i][j] = R_k(1)[i][j] of change_step, per order k */
    double unit[MAX_ORDER + 1][MAX_ORDER + 1][MAX_ORDER + 1];
    double *D;                      /* ROWS x n: D[j n + i] = nabla^j y_i */
    double *rows;                   /* (MAX_ORDER + 1) x n: scratch of change_step */
    double *J;                      /* n x n, column-major */
    lu_factors lu;                  /* of I - c J */
    double *y_pred, *psi, *y, *d, *delta, *f, *weight;
    double *sample;                 /* the state at a grid time */
} work;

/* ||v||: sqrt(mean((v_i weight_i)^2)), weight_i = 1 / (rtol |y_i| + atol). */
static double rms_norm(int n, const double *v, const double *weight)
{
    double sum = 0.0;
    for (int i = 0; i < n; ++i) {
        double r = v[i] * weight[i];
        sum += r * r;
    }
    return sqrt(sum / n);
}

static int all_finite(int n, const double *v)
{
    for (int i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

static void error_weights(const work *w, const double *y)
{
    for (int i = 0; i < w->n; ++i) {
        w->weight[i] = 1.0 / (w->problem->rtol * fabs(y[i]) + w->problem->atol);
    }
}

/* R(r)[i][j] = prod_{m=1..i} (m - 1 - r j) / m (R[0][j] = 1), i, j = 0 ... order: the
 * differences of the interpolant at t_n - r h j in terms of the old ones. */
static void difference_matrix(int order, double r, double R[MAX_ORDER + 1][MAX_ORDER + 1])
{
    for (int j = 0; j <= order; ++j) {
        R[0][j] = 1.0;
        for (int i = 1; i <= order; ++i) {
            R[i][j] = R[i - 1][j] * ((i - 1) - r * j) / i;
        }
    }
}

/* Rescale the differences 0 ... order for a step size changed by the factor r:
 * D_new[j] = sum_i (R(r) R(1))[i][j] D[i] (Shampine and Reichelt, Section 2.3). Row 0 (the
 * state) is unchanged, and it does not enter the others: (R(r) R(1))[i][0] = [i == 0] and
 * (R(r) R(1))[0][j] = sum_l (-1)^l C(j, l) = 0 for j >= 1. */
static void change_step(work *w, int order, double r)
{
    double R[MAX_ORDER + 1][MAX_ORDER + 1];
    int n = w->n;
    difference_matrix(order, r, R);
    for (int j = 1; j <= order; ++j) {
        double *out = w->rows + (size_t)j * n;
        for (int i = 1; i <= order; ++i) {
            double coefficient = 0.0;             /* (R(r) R(1))[i][j] */
            for (int l = 1; l <= order; ++l) {
                coefficient += R[i][l] * w->unit[order][l][j];
            }
            const double *row = w->D + (size_t)i * n;
            if (i == 1) {
                for (int c = 0; c < n; ++c) {
                    out[c] = coefficient * row[c];
                }
            } else {
                add_scaled(0, n, coefficient, row, out);
            }
        }
    }
    memcpy(w->D + n, w->rows + n, sizeof(double) * (size_t)order * n);
}

/* Newton's backward interpolation of the last step (t_new - h, t_new] at t, order k. */
static void interpolate(const work *w, int order, double t_new, double h, double t,
                        double *out)
{
    int n = w->n;
    memcpy(out, w->D, sizeof(double) * (size_t)n);
    double product = 1.0;
    for (int j = 1; j <= order; ++j) {
        product *= (t - (t_new - (j - 1) * h)) / (j * h);
        add_scaled(0, n, product, w->D + (size_t)j * n, out);
    }
}

/* Initial step size for a first-order start: Hairer, Norsett and Wanner, "Solving Ordinary
 * Differential Equations I", Section II.4 (the starting step algorithm). f0 = f(t0, y0). */
static int initial_step(work *w, double t0, const double *y0, const double *f0,
                        double span, double *h)
{
    int n = w->n;
    error_weights(w, y0);
    double d0 = rms_norm(n, y0, w->weight), d1 = rms_norm(n, f0, w->weight);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    if (h0 > span) {
        h0 = span;
    }
    for (int i = 0; i < n; ++i) {
        w->y[i] = y0[i] + h0 * f0[i];
    }
    if (w->problem->rhs(w->problem->model, t0 + h0, w->y, w->f) != 0) {
        return FLNN_CSIM_MODEL_ERROR;
    }
    w->count[FLNN_CSIM_RHS_CALLS] += 1;
    if (!all_finite(n, w->f)) {
        *h = h0 * 1e-3;                  /* a cautious start; the step control takes over */
        return FLNN_CSIM_OK;
    }
    for (int i = 0; i < n; ++i) {
        w->delta[i] = w->f[i] - f0[i];
    }
    double d2 = rms_norm(n, w->delta, w->weight) / h0;
    double larger = d1 > d2 ? d1 : d2;
    double h1 = larger <= 1e-15 ? fmax(1e-6, h0 * 1e-3) : sqrt(0.01 / larger);
    double candidate = 100.0 * h0 < h1 ? 100.0 * h0 : h1;
    *h = candidate < span ? candidate : span;
    return FLNN_CSIM_OK;
}

/* Factor I - c J. Returns 1 when singular. */
static int factor(work *w, double c)
{
    int n = w->n;
    for (size_t i = 0; i < (size_t)n * n; ++i) {
        w->lu.a[i] = -c * w->J[i];
    }
    for (int i = 0; i < n; ++i) {
        w->lu.a[i + (size_t)i * n] += 1.0;
    }
    w->count[FLNN_CSIM_LU] += 1;
    return lu_factor(&w->lu);
}

/* Outcome of one Newton solve. */
enum newton_outcome { CONVERGED, DIVERGED, NON_FINITE, MODEL_ERROR };

/* Solve d = c f(t_new, y_pred + d) - psi with the current LU; y = y_pred + d on success.
 * The contraction rate is carried from step to step in *rate (negative: not known, e.g.
 * after a new LU), so a step whose first correction is small enough for the known rate
 * needs one f only. tol bounds the estimated remaining error ||d* - d||; *iterations
 * receives the iterations made. A non-finite f makes the correction non-finite. */
static int newton(work *w, double t_new, double c, double tol, double *rate, int *iterations)
{
    int n = w->n;
    const flnn_csim_problem *pb = w->problem;
    double previous = -1.0;
    memcpy(w->y, w->y_pred, sizeof(double) * (size_t)n);
    memset(w->d, 0, sizeof(double) * (size_t)n);
    for (int it = 0; it < NEWTON_MAX_ITERATIONS; ++it) {
        if (pb->rhs(pb->model, t_new, w->y, w->f) != 0) {
            return MODEL_ERROR;
        }
        w->count[FLNN_CSIM_RHS_CALLS] += 1;
        for (int i = 0; i < n; ++i) {
            w->delta[i] = c * w->f[i] - w->psi[i] - w->d[i];
        }
        lu_solve(&w->lu, w->delta);
        w->count[FLNN_CSIM_NEWTON_ITERATIONS] += 1;
        *iterations = it + 1;
        double size = rms_norm(n, w->delta, w->weight);
        if (!isfinite(size)) {
            return NON_FINITE;
        }
        if (previous > 0.0) {
            *rate = size / previous;
            if (*rate >= 1.0 ||
                pow(*rate, NEWTON_MAX_ITERATIONS - it) / (1.0 - *rate) * size > tol) {
                return DIVERGED;
            }
        }
        for (int i = 0; i < n; ++i) {
            w->y[i] += w->delta[i];
            w->d[i] += w->delta[i];
        }
        if (size == 0.0 || (*rate >= 0.0 && *rate < 1.0 && *rate / (1.0 - *rate) * size < tol)) {
            return CONVERGED;
        }
        previous = size;
    }
    return DIVERGED;
}

/* Hand every grid sample in (t_old, t_new] of the accepted step to the sample callback;
 * 1 when it asks to stop. */
static int emit(work *w, int order, double t_new, double h, const double *grid,
                long samples, long *next)
{
    const flnn_csim_problem *pb = w->problem;
    while (*next < samples && grid[*next] <= t_new) {
        long index = (*next)++;
        interpolate(w, order, t_new, h, grid[index], w->sample);
        w->count[FLNN_CSIM_SAMPLES] = index + 1;
        if (pb->sample(pb->model, index, grid[index], w->sample) != 0) {
            return 1;
        }
    }
    return 0;
}

static int valid_input(const flnn_csim_problem *pb, const double *grid, long samples,
                       const double *y0)
{
    if (pb == NULL || pb->rhs == NULL || pb->jac == NULL || pb->sample == NULL ||
        grid == NULL || y0 == NULL ||
        pb->n < 1 || pb->n > FLNN_CSIM_MAX_STATES || samples < 1 || pb->max_steps < 1 ||
        !(pb->rtol >= 0.0) || !(pb->atol > 0.0) || !isfinite(pb->rtol) ||
        !isfinite(pb->atol) || !isfinite(grid[0]) || !all_finite(pb->n, y0)) {
        return 0;
    }
    for (long i = 1; i < samples; ++i) {
        if (!(grid[i] > grid[i - 1]) || !isfinite(grid[i])) {
            return 0;
        }
    }
    return 1;
}

/* The work arrays, in one block of doubles and one of ints; NULL when out of memory. */
static double *allocate(work *w, int n)
{
    size_t doubles = (size_t)(ROWS + MAX_ORDER + 1) * n + 2 * (size_t)n * n + 9 * (size_t)n;
    double *block = calloc(doubles, sizeof(double));
    int *integers = malloc(sizeof(int) * 4 * (size_t)n);
    if (block == NULL || integers == NULL) {
        free(block);
        free(integers);
        return NULL;
    }
    w->D = block;
    w->rows = w->D + (size_t)ROWS * n;
    w->J = w->rows + (size_t)(MAX_ORDER + 1) * n;
    w->lu.n = n;
    w->lu.a = w->J + (size_t)n * n;
    w->lu.inverse = w->lu.a + (size_t)n * n;
    w->lu.pivot = integers;
    w->lu.lower_first = integers + n;
    w->lu.lower_last = integers + 2 * n;
    w->lu.upper_first = integers + 3 * n;
    w->y_pred = w->lu.inverse + n;
    w->psi = w->y_pred + n;
    w->y = w->psi + n;
    w->d = w->y + n;
    w->delta = w->d + n;
    w->f = w->delta + n;
    w->weight = w->f + n;
    w->sample = w->weight + n;
    return block;
}

static void coefficients(work *w)
{
    w->gamma[0] = 0.0;
    for (int k = 1; k <= MAX_ORDER + 1; ++k) {
        w->gamma[k] = w->gamma[k - 1] + 1.0 / k;
    }
    for (int k = 0; k <= MAX_ORDER + 1; ++k) {
        double kappa = k <= MAX_ORDER ? KAPPA[k] : 0.0;
        w->alpha[k] = (1.0 - kappa) * w->gamma[k];
        w->error_const[k] = kappa * w->gamma[k] + 1.0 / (k + 1);
    }
    for (int k = 1; k <= MAX_ORDER; ++k) {
        difference_matrix(k, 1.0, w->unit[k]);
    }
}

/* Order and step factor after k+1 equal steps: the largest of the factors the error
 * estimates of orders k-1, k, k+1 allow (weights of the new state in w->weight). */
static double choose_order(const work *w, int *order, double error_norm, double safety)
{
    int n = w->n, k = *order;
    double norms[3], best = 0.0;
    int best_index = 1;
    norms[0] = k > 1 ? w->error_const[k - 1] * rms_norm(n, w->D + (size_t)k * n, w->weight)
                     : HUGE_VAL;
    norms[1] = error_norm;
    norms[2] = k < MAX_ORDER
                   ? w->error_const[k + 1] * rms_norm(n, w->D + (size_t)(k + 2) * n, w->weight)
                   : HUGE_VAL;
    for (int i = 0; i < 3; ++i) {
        double factor_i = norms[i] > 0.0 ? pow(norms[i], -1.0 / (k + i)) : MAX_FACTOR;
        if (isnan(factor_i)) {
            factor_i = 0.0;
        }
        if (factor_i > best) {
            best = factor_i;
            best_index = i;
        }
    }
    *order = k + best_index - 1;
    double r = safety * best;
    return r > MAX_FACTOR ? MAX_FACTOR : r;
}

/* The step factor (and order) after an error-test failure: the estimate of order k, or of
 * order k-1 when that allows a larger step (its error is that of the differences the
 * step would have made, D_k + d; e.g. at a kink of f). */
static double reduce_after_failure(work *w, int *order, double error_norm, double safety)
{
    int n = w->n, k = *order;
    double r = safety * pow(error_norm, -1.0 / (k + 1));
    if (k > 1) {
        const double *Dk = w->D + (size_t)k * n;
        for (int i = 0; i < n; ++i) {
            w->delta[i] = Dk[i] + w->d[i];
        }
        double lower = w->error_const[k - 1] * rms_norm(n, w->delta, w->weight);
        double r_lower = lower > 0.0 ? safety * pow(lower, -1.0 / k) : MAX_FACTOR;
        if (r_lower > r) {
            *order = k - 1;
            r = r_lower;
        }
    }
    r = r < MIN_FACTOR ? MIN_FACTOR : r;
    return r > 0.9 ? 0.9 : r;
}

/* Predictor y0 = sum_{j<=k} D_j, psi = sum_{1<=j<=k} gamma_j D_j / alpha_k, and the weights
 * of y0. */
static void predict(work *w, int order)
{
    int n = w->n;
    memcpy(w->y_pred, w->D, sizeof(double) * (size_t)n);
    memset(w->psi, 0, sizeof(double) * (size_t)n);
    for (int j = 1; j <= order; ++j) {
        const double *row = w->D + (size_t)j * n;
        add_scaled(0, n, 1.0, row, w->y_pred);
        add_scaled(0, n, w->gamma[j] / w->alpha[order], row, w->psi);
    }
    error_weights(w, w->y_pred);
}

/* The differences after an accepted step with correction d (Shampine and Reichelt, (2.6)):
 * D_{k+2} = d - D_{k+1}, D_{k+1} = d, D_j += D_{j+1} for j = k ... 0. */
static void update_differences(work *w, int order)
{
    int n = w->n;
    double *next = w->D + (size_t)(order + 1) * n, *after = next + n;
    for (int i = 0; i < n; ++i) {
        after[i] = w->d[i] - next[i];
        next[i] = w->d[i];
    }
    for (int j = order; j >= 0; --j) {
        add_scaled(0, n, 1.0, w->D + (size_t)(j + 1) * n, w->D + (size_t)j * n);
    }
}

/* The failure status of a step that cannot be completed. */
static int failure(int last_non_finite, int fallback)
{
    return last_non_finite ? FLNN_CSIM_NON_FINITE : fallback;
}

/* f(t0, y0), J(t0, y0), the first step size and the first-order differences. */
static int start(work *w, double t0, double t_end, const double *y0, double *h)
{
    const flnn_csim_problem *pb = w->problem;
    int n = w->n;
    if (pb->rhs(pb->model, t0, y0, w->d) != 0) {     /* f0 kept in d over initial_step */
        return FLNN_CSIM_MODEL_ERROR;
    }
    w->count[FLNN_CSIM_RHS_CALLS] += 1;
    if (!all_finite(n, w->d)) {
        return FLNN_CSIM_NON_FINITE;
    }
    int status = initial_step(w, t0, y0, w->d, t_end - t0, h);
    if (status != FLNN_CSIM_OK) {
        return status;
    }
    if (pb->jac(pb->model, t0, y0, w->J) != 0) {
        return FLNN_CSIM_MODEL_ERROR;
    }
    w->count[FLNN_CSIM_JACOBIANS] += 1;
    memcpy(w->D, y0, sizeof(double) * (size_t)n);
    for (int i = 0; i < n; ++i) {
        w->D[(size_t)n + i] = *h * w->d[i];
    }
    return FLNN_CSIM_OK;
}

/* What the LU factors in w->lu are: none (or of an old J), of I - c J for the step about
 * to be taken, or of I - c' J for an earlier step size (c' = c_lu in run). */
enum lu_state { LU_NONE, LU_CURRENT, LU_OTHER_STEP };

/* The step loop from grid[0] (differences set up by start) to the last grid time. */
static int run(work *w, double h, const double *grid, long samples, double *t_reached)
{
    const flnn_csim_problem *pb = w->problem;
    long long *count = w->count;
    int n = w->n, order = 1, equal_steps = 0, lu = LU_NONE, jac_fresh = 1, need_jac = 0;
    int newton_failures = 0, last_non_finite = 0;
    long next = 1;
    double t = grid[0], t_end = grid[samples - 1], rate = -1.0, c_lu = 0.0;
    while (t < t_end) {
        if (count[FLNN_CSIM_STEPS] >= pb->max_steps) {
            return FLNN_CSIM_TOO_MANY_STEPS;
        }
        if (h < 10.0 * (nextafter(t, HUGE_VAL) - t)) {
            return failure(last_non_finite, FLNN_CSIM_STEP_TOO_SMALL);
        }
        double t_new = t + h;
        if (t_new >= t_end) {                 /* the last step ends at the last grid time */
            if (t_end - t < h) {
                change_step(w, order, (t_end - t) / h);
                h = t_end - t;
                equal_steps = 0;
                lu = lu == LU_NONE ? LU_NONE : LU_OTHER_STEP;
            }
            t_new = t_end;
        }
        predict(w, order);
        if (need_jac) {                       /* retrying after a Newton failure */
            if (pb->jac(pb->model, t_new, w->y_pred, w->J) != 0) {
                return FLNN_CSIM_MODEL_ERROR;
            }
            count[FLNN_CSIM_JACOBIANS] += 1;
            jac_fresh = 1;
            need_jac = 0;
            lu = LU_NONE;
        }
        double c = h / w->alpha[order];
        int outcome = DIVERGED, iterations = NEWTON_MAX_ITERATIONS;
        if (lu == LU_OTHER_STEP && fabs(c / c_lu - 1.0) <= STALE_C) {
            lu = LU_CURRENT;       /* the factors of a nearby c still serve ... */
            rate = -1.0;           /* ... at another contraction rate */
        }
        if (lu != LU_CURRENT) {
            rate = -1.0;
            c_lu = c;
            lu = factor(w, c) == 0 ? LU_CURRENT : LU_NONE;
        }
        if (lu == LU_CURRENT) {
            outcome = newton(w, t_new, c, NEWTON_COEFFICIENT / w->error_const[order], &rate,
                             &iterations);
        }
        if (outcome == MODEL_ERROR) {
            return FLNN_CSIM_MODEL_ERROR;
        }
        if (outcome != CONVERGED) {           /* a new J, and a smaller step if J was new */
            count[FLNN_CSIM_NEWTON_FAILURES] += 1;
            last_non_finite = outcome == NON_FINITE;
            if (++newton_failures > MAX_NEWTON_FAILURES) {
                return failure(last_non_finite, FLNN_CSIM_NEWTON_FAILURE);
            }
            if (jac_fresh || outcome == NON_FINITE) {
                change_step(w, order, NEWTON_FAILURE_FACTOR);
                h *= NEWTON_FAILURE_FACTOR;
                equal_steps = 0;
            }
            need_jac = outcome != NON_FINITE;   /* at the retried step's predictor */
            lu = LU_NONE;
            continue;
        }
        /* a step that needed more Newton iterations gets a more cautious next step */
        double safety = 0.9 * (2 * NEWTON_MAX_ITERATIONS + 1) /
                        (2 * NEWTON_MAX_ITERATIONS + iterations);
        error_weights(w, w->y);
        double error_norm = w->error_const[order] * rms_norm(n, w->d, w->weight);
        if (error_norm > 1.0) {
            count[FLNN_CSIM_ERROR_FAILURES] += 1;
            double r = reduce_after_failure(w, &order, error_norm, safety);
            change_step(w, order, r);
            h *= r;
            equal_steps = 0;
            lu = lu == LU_NONE ? LU_NONE : LU_OTHER_STEP;
            last_non_finite = 0;
            continue;
        }
        count[FLNN_CSIM_STEPS] += 1;
        newton_failures = 0;
        last_non_finite = 0;
        if (!jac_fresh && (iterations > 2 || rate > SLOW_RATE)) {   /* J has aged: renew */
            if (pb->jac(pb->model, t_new, w->y, w->J) != 0) {
                return FLNN_CSIM_MODEL_ERROR;
            }
            count[FLNN_CSIM_JACOBIANS] += 1;
            lu = LU_NONE;
        }
        jac_fresh = 0;
        update_differences(w, order);
        t = t_new;
        *t_reached = t;
        if (emit(w, order, t_new, h, grid, samples, &next)) {
            return FLNN_CSIM_STOPPED;
        }
        if (++equal_steps < order + 1) {
            continue;
        }
        int new_order = order;
        double r = choose_order(w, &new_order, error_norm, safety);
        if (new_order == order && r >= 1.0 && r < KEEP_FACTOR) {
            continue;
        }
        order = new_order;
        change_step(w, order, r);
        h *= r;
        equal_steps = 0;
        lu = lu == LU_NONE ? LU_NONE : LU_OTHER_STEP;
    }
    return next < samples ? FLNN_CSIM_STEP_TOO_SMALL : FLNN_CSIM_OK;
}

int flnn_csim_bdf_integrate(const flnn_csim_problem *problem, const double *grid,
                            long samples, const double *y0, double *t_reached,
                            long long *counters)
{
    work w;
    memset(counters, 0, sizeof(long long) * FLNN_CSIM_COUNTERS);
    *t_reached = grid != NULL ? grid[0] : 0.0;
    if (!valid_input(problem, grid, samples, y0)) {
        return FLNN_CSIM_BAD_INPUT;
    }
    int n = problem->n;
    memset(&w, 0, sizeof w);
    w.n = n;
    w.problem = problem;
    w.count = counters;
    coefficients(&w);
    double *block = allocate(&w, n);
    if (block == NULL) {
        return FLNN_CSIM_NO_MEMORY;
    }
    counters[FLNN_CSIM_SAMPLES] = 1;
    int status = FLNN_CSIM_OK;
    double h = 0.0;
    if (problem->sample(problem->model, 0, grid[0], y0) != 0) {
        status = FLNN_CSIM_STOPPED;
    } else if (samples > 1) {
        status = start(&w, grid[0], grid[samples - 1], y0, &h);
        if (status == FLNN_CSIM_OK) {
            status = run(&w, h, grid, samples, t_reached);
        }
    }
    free(block);
    free(w.lu.pivot);
    return status;
}
