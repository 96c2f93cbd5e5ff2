/* api.c -- the API of <prefix>.h over the CasADi-generated kernels of <prefix>_casadi.c.
 *
 * Plain C, the same for every scenario, controller set and prefix: flnn-sym writes it into
 * <prefix>.c after `#include "<prefix>_config.h"`, the header that holds what changes (the
 * names, the controllers, the design constants, the status texts). To compile or lint it on
 * its own, include a configuration header first:
 *
 *     gcc -std=c99 -Wall -Wextra -Wpedantic -include DIR/<prefix>_config.h -I DIR -c api.c
 *
 * Names it takes from the configuration header:
 *   API_NAME(x)         the prefixed lower-case name: API_NAME(init) is <prefix>_init
 *   API_CONST(X)        the prefixed upper-case name: API_CONST(OK) is <PREFIX>_OK
 *   API_CASADI_HEADER, API_CASADI_SOURCE   the CasADi-generated files, as "..." strings
 *   API_CONTROLLERS(X)  X(id, kernel) for each controller: its enum constant and the stem
 *                       of its kernels kernel##_law, kernel##_leakage, kernel##_update and
 *                       of its initial weights kernel##_W_hat0, kernel##_Delta_hat0
 *   API_STATUS_TEXTS(X) X(code, text) for each status code
 *   API_NAME(k)         the design constants (static const)
 */
#ifndef API_CONFIG
#error "api.c is compiled over a configuration header: include <prefix>_config.h first"
#endif

#include <math.h>

#if defined(__FAST_MATH__)
#error "the controller library needs IEEE arithmetic for its non-finite checks: do not use -ffast-math"
#endif

/* CasADi's calling convention passes iw, w and mem, which these SX kernels leave unused:
 * -Wunused-parameter is the one warning switched off, for the generated file only. */
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
#include API_CASADI_HEADER
#include API_CASADI_SOURCE
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

/* 1 when every x[i] is finite. x - x is exactly 0 for a finite x and NaN for a NaN or an
 * infinity (IEEE 754), so the sum is 0 exactly when all are finite; branch-free, so the
 * cost does not depend on the data. */
static int API_NAME(all_finite)(const double *x, int n)
{
    double zero = 0.0;
    int i;
    for (i = 0; i < n; ++i) {
        zero += x[i] - x[i];
    }
    return zero == 0.0;
}

static void API_NAME(fill)(double *x, int n, double value)
{
    int i;
    for (i = 0; i < n; ++i) {
        x[i] = value;
    }
}

static void API_NAME(copy)(double *dst, const double *src, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        dst[i] = src[i];
    }
}

/* Each kernel is inlined into its one caller (GCC and Clang: flatten), where the compiler
 * can see that CasADi's argument pointers are never NULL and drop its checks. */
#if defined(__GNUC__)
#define API_FLATTEN __attribute__((flatten))
#else
#define API_FLATTEN
#endif

/* The work arrays of CasADi kernel `fn`, on the stack (sizes from <prefix>_casadi.h). */
#define API_KERNEL_FRAME(fn)                  \
    const casadi_real *arg[fn##_SZ_ARG];      \
    casadi_real *res[fn##_SZ_RES];            \
    casadi_int iw[fn##_SZ_IW + 1];            \
    casadi_real w[fn##_SZ_W + 1]

/* One call wrapper per kernel of a controller: law (torque and adaptation derivative),
 * leakage ((I + h L)^-1) and update (the semi-implicit step). */
#define API_DEFINE_KERNELS(id, kernel)                                                        \
    API_FLATTEN static int kernel##_law_call(                                                 \
        const double *q, const double *dq, const double *q_d, const double *dq_d,             \
        const double *ddq_d, const double *W_hat, const double *Delta_hat, const double *k,   \
        double *tau, double *u_c, double *f_hat, double *dW_hat, double *dDelta_hat)          \
    {                                                                                         \
        API_KERNEL_FRAME(kernel##_law);                                                       \
        arg[0] = q;                                                                           \
        arg[1] = dq;                                                                          \
        arg[2] = q_d;                                                                         \
        arg[3] = dq_d;                                                                        \
        arg[4] = ddq_d;                                                                       \
        arg[5] = W_hat;                                                                       \
        arg[6] = Delta_hat;                                                                   \
        arg[7] = k;                                                                           \
        res[0] = tau;                                                                         \
        res[1] = u_c;                                                                         \
        res[2] = f_hat;                                                                       \
        res[3] = dW_hat;                                                                      \
        res[4] = dDelta_hat;                                                                  \
        return kernel##_law(arg, res, iw, w, 0);                                              \
    }                                                                                         \
                                                                                              \
    API_FLATTEN static int kernel##_leakage_call(const double *h, const double *k,            \
                                                 double *S_W, double *S_Delta)                \
    {                                                                                         \
        API_KERNEL_FRAME(kernel##_leakage);                                                   \
        arg[0] = h;                                                                           \
        arg[1] = k;                                                                           \
        res[0] = S_W;                                                                         \
        res[1] = S_Delta;                                                                     \
        return kernel##_leakage(arg, res, iw, w, 0);                                          \
    }                                                                                         \
                                                                                              \
    API_FLATTEN static int kernel##_update_call(                                              \
        const double *h, const double *W_hat, const double *Delta_hat, const double *dW_hat,  \
        const double *dDelta_hat, const double *S_W, const double *S_Delta, double *W_next,   \
        double *Delta_next)                                                                   \
    {                                                                                         \
        API_KERNEL_FRAME(kernel##_update);                                                    \
        arg[0] = h;                                                                           \
        arg[1] = W_hat;                                                                       \
        arg[2] = Delta_hat;                                                                   \
        arg[3] = dW_hat;                                                                      \
        arg[4] = dDelta_hat;                                                                  \
        arg[5] = S_W;                                                                         \
        arg[6] = S_Delta;                                                                     \
        res[0] = W_next;                                                                      \
        res[1] = Delta_next;                                                                  \
        return kernel##_update(arg, res, iw, w, 0);                                           \
    }

API_CONTROLLERS(API_DEFINE_KERNELS)

/* `case id:` for every controller of the library. */
#define API_KNOWN_CASE(id, kernel) case id:

int API_NAME(init)(API_NAME(state) *state, API_NAME(controller) controller)
{
    if (state == NULL) {
        return API_CONST(ERR_ARGUMENT);
    }
    switch (controller) {
#define API_INIT_CASE(id, kernel)                                                            \
    case id:                                                                                 \
        state->controller = controller;                                                      \
        API_NAME(copy)(state->W_hat, kernel##_W_hat0, API_CONST(W_HAT_SIZE));                \
        API_NAME(copy)(state->Delta_hat, kernel##_Delta_hat0, API_CONST(DELTA_HAT_SIZE));    \
        break;
    API_CONTROLLERS(API_INIT_CASE)
#undef API_INIT_CASE
    default:
        return API_CONST(ERR_ARGUMENT);
    }
    state->k = API_NAME(k);
    state->t = 0.0;
    API_NAME(fill)(state->tau, 2, 0.0);
    API_NAME(fill)(state->u_c, 2, 0.0);
    API_NAME(fill)(state->f_hat, 2, 0.0);
    API_NAME(fill)(state->dW_hat, API_CONST(W_HAT_SIZE), 0.0);
    API_NAME(fill)(state->dDelta_hat, API_CONST(DELTA_HAT_SIZE), 0.0);
    state->derivative_valid = 0;
    state->h = 0.0;
    API_NAME(fill)(state->S_W, API_CONST(S_W_SIZE), 0.0);
    API_NAME(fill)(state->S_Delta, API_CONST(S_DELTA_SIZE), 0.0);
    return API_CONST(OK);
}

static void API_NAME(clear_outputs)(API_NAME(state) *state)
{
    API_NAME(fill)(state->tau, 2, 0.0);
    API_NAME(fill)(state->u_c, 2, 0.0);
    API_NAME(fill)(state->f_hat, 2, 0.0);
    API_NAME(fill)(state->dW_hat, API_CONST(W_HAT_SIZE), 0.0);
    API_NAME(fill)(state->dDelta_hat, API_CONST(DELTA_HAT_SIZE), 0.0);
    state->derivative_valid = 0;
}

int API_NAME(torque)(API_NAME(state) *state, double t, const double q[2], const double dq[2],
                     const double q_d[2], const double dq_d[2], const double ddq_d[2],
                     double tau_out[2])
{
    int rc = -1;
    if (tau_out == NULL) {
        return API_CONST(ERR_ARGUMENT);
    }
    tau_out[0] = 0.0;
    tau_out[1] = 0.0;
    if (state == NULL || q == NULL || dq == NULL || q_d == NULL || dq_d == NULL
        || ddq_d == NULL) {
        return API_CONST(ERR_ARGUMENT);
    }
    switch (state->controller) {
    API_CONTROLLERS(API_KNOWN_CASE)
        break;
    default:
        return API_CONST(ERR_ARGUMENT);
    }
    state->derivative_valid = 0;
    if (!((isfinite(t) != 0) & API_NAME(all_finite)(q, 2) & API_NAME(all_finite)(dq, 2)
          & API_NAME(all_finite)(q_d, 2) & API_NAME(all_finite)(dq_d, 2)
          & API_NAME(all_finite)(ddq_d, 2))) {
        API_NAME(clear_outputs)(state);
        return API_CONST(ERR_NONFINITE_INPUT);
    }
    switch (state->controller) {
#define API_LAW_CASE(id, kernel)                                                             \
    case id:                                                                                 \
        rc = kernel##_law_call(q, dq, q_d, dq_d, ddq_d, state->W_hat, state->Delta_hat,      \
                               state->k, state->tau, state->u_c, state->f_hat,               \
                               state->dW_hat, state->dDelta_hat);                            \
        break;
    API_CONTROLLERS(API_LAW_CASE)
#undef API_LAW_CASE
    default:
        return API_CONST(ERR_ARGUMENT);
    }
    /* A non-finite derivative with a finite torque is caught by the step, which then
     * returns ERR_NONFINITE_OUTPUT and commits nothing. */
    if (rc != 0 || !(API_NAME(all_finite)(state->tau, 2) & API_NAME(all_finite)(state->u_c, 2)
                     & API_NAME(all_finite)(state->f_hat, 2))) {
        API_NAME(clear_outputs)(state);
        return API_CONST(ERR_NONFINITE_OUTPUT);
    }
    state->t = t;
    state->derivative_valid = 1;
    tau_out[0] = state->tau[0];
    tau_out[1] = state->tau[1];
    return API_CONST(OK);
}

int API_NAME(step)(API_NAME(state) *state, double h)
{
    double W_next[API_CONST(W_HAT_SIZE)], Delta_next[API_CONST(DELTA_HAT_SIZE)];
    int rc = -1;
    if (state == NULL || !isfinite(h) || !(h > 0.0)) {
        return API_CONST(ERR_ARGUMENT);
    }
    switch (state->controller) {
    API_CONTROLLERS(API_KNOWN_CASE)
        break;
    default:
        return API_CONST(ERR_ARGUMENT);
    }
    if (!state->derivative_valid) {
        return API_CONST(ERR_NO_TORQUE);
    }
    state->derivative_valid = 0;
    if (h != state->h) {           /* (I + h L)^-1 for a new period */
        state->h = 0.0;
        switch (state->controller) {
#define API_LEAKAGE_CASE(id, kernel)                                                         \
        case id:                                                                             \
            rc = kernel##_leakage_call(&h, state->k, state->S_W, state->S_Delta);            \
            break;
        API_CONTROLLERS(API_LEAKAGE_CASE)
#undef API_LEAKAGE_CASE
        default:
            return API_CONST(ERR_ARGUMENT);
        }
        if (rc != 0 || !(API_NAME(all_finite)(state->S_W, API_CONST(S_W_SIZE))
                         & API_NAME(all_finite)(state->S_Delta, API_CONST(S_DELTA_SIZE)))) {
            return API_CONST(ERR_NONFINITE_OUTPUT);
        }
        state->h = h;
    }
    switch (state->controller) {
#define API_UPDATE_CASE(id, kernel)                                                          \
    case id:                                                                                 \
        rc = kernel##_update_call(&h, state->W_hat, state->Delta_hat, state->dW_hat,         \
                                  state->dDelta_hat, state->S_W, state->S_Delta, W_next,     \
                                  Delta_next);                                               \
        break;
    API_CONTROLLERS(API_UPDATE_CASE)
#undef API_UPDATE_CASE
    default:
        return API_CONST(ERR_ARGUMENT);
    }
    if (rc != 0 || !(API_NAME(all_finite)(W_next, API_CONST(W_HAT_SIZE))
                     & API_NAME(all_finite)(Delta_next, API_CONST(DELTA_HAT_SIZE)))) {
        return API_CONST(ERR_NONFINITE_OUTPUT);
    }
    API_NAME(copy)(state->W_hat, W_next, API_CONST(W_HAT_SIZE));
    API_NAME(copy)(state->Delta_hat, Delta_next, API_CONST(DELTA_HAT_SIZE));
    return API_CONST(OK);
}

const char *API_NAME(status_string)(int status)
{
    switch (status) {
#define API_STATUS_CASE(code, text)                                                          \
    case code:                                                                               \
        return text;
    API_STATUS_TEXTS(API_STATUS_CASE)
#undef API_STATUS_CASE
    default:
        return "unknown status";
    }
}
