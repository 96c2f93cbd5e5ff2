/* api.c -- the API of <prefix>.h over the internal kernels of <prefix>_kernels.h.
 *
 * Plain C, the same for every scenario, controller set, prefix and real type: flnn-sym
 * writes it into <prefix>.c after `#include "<prefix>_config.h"`, the header that holds what
 * changes (the names, the controllers, the design constants, the status texts). To compile
 * or lint it on its own, include a configuration header first:
 *
 *     gcc -std=c99 -Wall -Wextra -Wpedantic -include DIR/<prefix>_config.h -I DIR -c api.c
 *
 * Names it takes from the configuration header:
 *   API_NAME(x)         the prefixed lower-case name: API_NAME(init) is <prefix>_init
 *   API_CONST(X)        the prefixed upper-case name: API_CONST(OK) is <PREFIX>_OK
 *   API_KERNELS         the internal kernels (static functions), as a "..." string
 *   API_CONTROLLERS(X)  X(id, kernel) for each controller: its enum constant and the stem
 *                       of its kernels kernel##_law, kernel##_leakage, kernel##_update, of
 *                       its initial weights kernel##_W_hat0, kernel##_Delta_hat0 and of
 *                       kernel##_ADAPTS_DELTA (0: its step keeps Delta_hat)
 *   API_STATUS_TEXTS(X) X(code, text) for each status code
 *   API_NAME(k)         the design constants (static const)
 *   API_TAU_MAX         (optional) the torque limits, {T1, T2}
 * and from <prefix>.h: API_NAME(real), the real type, and API_CONST(REAL_BITS), 32 or 64.
 */
#ifndef API_CONFIG
#error "api.c is compiled over a configuration header: include <prefix>_config.h first"
#endif

#include <math.h>
#include <stdint.h>
#include <string.h>

#if defined(__FAST_MATH__)
#error "the controller library is written for IEEE arithmetic: do not use -ffast-math (-ffinite-math-only alone is harmless: the finiteness checks read the bits)"
#endif

typedef API_NAME(real) api_real;

/* The internal kernels: static functions of this compile unit only. */
#include API_KERNELS

/* Finiteness and range on the bit pattern: an IEEE 754 number is a NaN or an infinity
 * exactly when its exponent bits are all ones, and for non-negative numbers the order of
 * the bit patterns (as unsigned integers) is the order of the numbers, with every NaN and
 * infinity above every finite number. Integer arithmetic, so no floating-point flag
 * (-ffinite-math-only, -fno-honor-nans, -fno-honor-infinities) can remove a check; a
 * fixed-size memcpy reads the bits (the defined way in C99). */
#if API_CONST(REAL_BITS) == 32
typedef uint32_t api_bits;
#define API_EXPONENT_MASK UINT32_C(0x7F800000)
#define API_MAGNITUDE_MASK UINT32_C(0x7FFFFFFF)
#else
typedef uint64_t api_bits;
#define API_EXPONENT_MASK UINT64_C(0x7FF0000000000000)
#define API_MAGNITUDE_MASK UINT64_C(0x7FFFFFFFFFFFFFFF)
#endif

/* Loops over the fixed-size arrays are unrolled where the compiler allows it (GCC and Clang
 * read `#pragma GCC unroll`; other compilers see nothing). */
#if defined(__GNUC__)
#define API_UNROLL _Pragma("GCC unroll 32")
#else
#define API_UNROLL
#endif

/* The bits of |x| (a fixed-size memcpy: one register move once compiled, and loops over it
 * vectorize). */
static api_bits API_NAME(magnitude)(api_real x)
{
    api_bits bits;
    memcpy(&bits, &x, sizeof bits);
    return bits & API_MAGNITUDE_MASK;
}

static uint32_t API_NAME(finite)(api_real x)
{
    return (uint32_t)(API_NAME(magnitude)(x) < API_EXPONENT_MASK);
}

/* The checks below accumulate m + (SIGN - 1 - bound) with OR: for a magnitude m (top bit
 * clear) the sum has its top bit set exactly when m > bound, and it cannot wrap. Integer
 * additions and ORs only, branch-free (the cost does not depend on the data) and
 * vectorizable. */
#define API_SIGN_BIT (API_MAGNITUDE_MASK ^ (api_bits)~(api_bits)0)
#define API_TOP_BIT(acc) ((uint32_t)((acc) >> (API_CONST(REAL_BITS) - 1)))

/* 1 when some x[i] is a NaN or an infinity (exactly: bit by bit). */
static uint32_t API_NAME(any_nonfinite)(const api_real *x, uint32_t n)
{
    const api_bits offset = API_SIGN_BIT - API_EXPONENT_MASK;
    api_bits acc = 0u;
    uint32_t i;
    API_UNROLL
    for (i = 0; i < n; ++i) {
        acc |= API_NAME(magnitude)(x[i]) + offset;
    }
    return API_TOP_BIT(acc);
}

/* The sum of the x[i]: a NaN or an infinity when some x[i] is one (IEEE 754 arithmetic
 * propagates them, whatever the compiler assumes), or when the sum overflows (|x| near the
 * largest number: a result to refuse as well). One addition per number and one bit test
 * (API_NAME(finite)) check the results the library commits. */
static api_real API_NAME(sum)(const api_real *x, uint32_t n)
{
    api_real sum = 0;
    uint32_t i;
    API_UNROLL
    for (i = 0; i < n; ++i) {
        sum += x[i];
    }
    return sum;
}

/* 1 when some signal is not a finite number with |x| <= API_CONST(SIGNAL_LIMIT) (NaNs and
 * infinities are above every finite number in this order), or t is not finite: one
 * accumulator for the eleven numbers. */
static uint32_t API_NAME(signals_rejected)(api_real t, const api_real q[2],
                                           const api_real dq[2], const api_real q_d[2],
                                           const api_real dq_d[2], const api_real ddq_d[2])
{
    const api_bits offset = API_SIGN_BIT - 1u - API_NAME(magnitude)(API_CONST(SIGNAL_LIMIT));
    api_bits acc = API_NAME(magnitude)(t) + (API_SIGN_BIT - API_EXPONENT_MASK);
    uint32_t i;
    API_UNROLL
    for (i = 0; i < 2; ++i) {
        acc |= (API_NAME(magnitude)(q[i]) + offset) | (API_NAME(magnitude)(dq[i]) + offset)
               | (API_NAME(magnitude)(q_d[i]) + offset) | (API_NAME(magnitude)(dq_d[i]) + offset)
               | (API_NAME(magnitude)(ddq_d[i]) + offset);
    }
    return API_TOP_BIT(acc);
}

/* 1 when h is a finite number > 0: its bits, as an unsigned integer, are in
 * [1, exponent mask) (the sign bit clear, not zero, not infinite, not NaN). */
static uint32_t API_NAME(valid_period)(api_real h)
{
    api_bits bits;
    memcpy(&bits, &h, sizeof bits);
    return (uint32_t)(bits - 1u < API_EXPONENT_MASK - 1u);
}

static void API_NAME(fill)(api_real *x, uint32_t n)
{
    uint32_t i;
    API_UNROLL
    for (i = 0; i < n; ++i) {
        x[i] = 0;
    }
}

static void API_NAME(copy)(api_real *dst, const api_real *src, uint32_t n)
{
    uint32_t i;
    API_UNROLL
    for (i = 0; i < n; ++i) {
        dst[i] = src[i];
    }
}

/* `case id:` for every controller of the library. */
#define API_KNOWN_CASE(id, kernel) case id:

static uint32_t API_NAME(known)(uint32_t controller)
{
    switch (controller) {
    API_CONTROLLERS(API_KNOWN_CASE)
        return 1u;
    default:
        return 0u;
    }
}

API_NAME(status) API_NAME(init)(API_NAME(state) *state, API_NAME(controller) controller)
{
    if (state == NULL) {
        return API_CONST(ERR_ARGUMENT);
    }
    switch (controller) {
#define API_INIT_CASE(id, kernel)                                                            \
    case id:                                                                                 \
        state->controller = (uint32_t)controller;                                            \
        API_NAME(copy)(state->W_hat, kernel##_W_hat0, API_CONST(W_HAT_SIZE));                \
        API_NAME(copy)(state->Delta_hat, kernel##_Delta_hat0, API_CONST(DELTA_HAT_SIZE));    \
        break;
    API_CONTROLLERS(API_INIT_CASE)
#undef API_INIT_CASE
    default:
        return API_CONST(ERR_ARGUMENT);
    }
    state->t = 0;
    API_NAME(fill)(state->tau, 2);
    API_NAME(fill)(state->u_c, 2);
    API_NAME(fill)(state->f_hat, 2);
    API_NAME(fill)(state->dW_hat, API_CONST(W_HAT_SIZE));
    API_NAME(fill)(state->dDelta_hat, API_CONST(DELTA_HAT_SIZE));
    state->derivative_valid = 0u;
    state->saturated = 0u;
    state->h = 0;
    API_NAME(fill)(state->S_W, API_CONST(S_W_SIZE));
    API_NAME(fill)(state->S_Delta, API_CONST(S_DELTA_SIZE));
    return API_CONST(OK);
}

API_NAME(status) API_NAME(set_weights)(API_NAME(state) *state,
                                       const api_real W_hat[API_CONST(W_HAT_SIZE)],
                                       const api_real Delta_hat[API_CONST(DELTA_HAT_SIZE)])
{
    if (state == NULL || W_hat == NULL || Delta_hat == NULL
        || !API_NAME(known)(state->controller)) {
        return API_CONST(ERR_ARGUMENT);
    }
    if (API_NAME(any_nonfinite)(W_hat, API_CONST(W_HAT_SIZE))
        | API_NAME(any_nonfinite)(Delta_hat, API_CONST(DELTA_HAT_SIZE))) {
        return API_CONST(ERR_NONFINITE_INPUT);
    }
    API_NAME(copy)(state->W_hat, W_hat, API_CONST(W_HAT_SIZE));
    API_NAME(copy)(state->Delta_hat, Delta_hat, API_CONST(DELTA_HAT_SIZE));
    state->derivative_valid = 0u;
    return API_CONST(OK);
}

static void API_NAME(clear_outputs)(API_NAME(state) *state)
{
    API_NAME(fill)(state->tau, 2);
    API_NAME(fill)(state->u_c, 2);
    API_NAME(fill)(state->f_hat, 2);
    API_NAME(fill)(state->dW_hat, API_CONST(W_HAT_SIZE));
    API_NAME(fill)(state->dDelta_hat, API_CONST(DELTA_HAT_SIZE));
    state->derivative_valid = 0u;
    state->saturated = 0u;
}

/* The torque limits (anti-windup): clamp tau to [-tau_max, tau_max] and, when a joint is
 * limited, freeze the adaptation (its derivative becomes zero, so the next step keeps
 * W_hat and Delta_hat). Outside the assumptions of Theorems 1 and 2. */
#ifdef API_TAU_MAX
static void API_NAME(saturate)(API_NAME(state) *state)
{
    static const api_real tau_max[2] = API_TAU_MAX;
    uint32_t i, limited = 0u;
    for (i = 0; i < 2; ++i) {
        if (state->tau[i] > tau_max[i]) {
            state->tau[i] = tau_max[i];
            limited = 1u;
        }
        else if (state->tau[i] < -tau_max[i]) {
            state->tau[i] = -tau_max[i];
            limited = 1u;
        }
    }
    state->saturated = limited;
    if (limited) {
        API_NAME(fill)(state->dW_hat, API_CONST(W_HAT_SIZE));
        API_NAME(fill)(state->dDelta_hat, API_CONST(DELTA_HAT_SIZE));
    }
}
#endif

/* The error path of a torque whose inputs failed the range check: which status, and
 * the zero outputs. Kept out of line (GCC, Clang: cold), off the real-time path. */
#if defined(__GNUC__)
#define API_COLD __attribute__((cold, noinline))
#else
#define API_COLD
#endif

static API_COLD API_NAME(status) API_NAME(refuse_inputs)(
    API_NAME(state) *state, api_real t, const api_real q[2], const api_real dq[2],
    const api_real q_d[2], const api_real dq_d[2], const api_real ddq_d[2], api_real tau_out[2])
{
    uint32_t nonfinite = (API_NAME(finite)(t) == 0u)
        | API_NAME(any_nonfinite)(q, 2) | API_NAME(any_nonfinite)(dq, 2)
        | API_NAME(any_nonfinite)(q_d, 2) | API_NAME(any_nonfinite)(dq_d, 2)
        | API_NAME(any_nonfinite)(ddq_d, 2);
    API_NAME(clear_outputs)(state);
    tau_out[0] = 0;
    tau_out[1] = 0;
    return nonfinite ? API_CONST(ERR_NONFINITE_INPUT) : API_CONST(ERR_INPUT_RANGE);
}

API_NAME(status) API_NAME(torque)(API_NAME(state) *state, api_real t, const api_real q[2],
                                  const api_real dq[2], const api_real q_d[2],
                                  const api_real dq_d[2], const api_real ddq_d[2],
                                  api_real tau_out[2])
{
    /* tau_out is written last, after every input has been read: it may alias any input. */
    if (tau_out == NULL) {
        return API_CONST(ERR_ARGUMENT);
    }
    if (state == NULL || q == NULL || dq == NULL || q_d == NULL || dq_d == NULL
        || ddq_d == NULL) {
        tau_out[0] = 0;
        tau_out[1] = 0;
        return API_CONST(ERR_ARGUMENT);
    }
    if (API_NAME(signals_rejected)(t, q, dq, q_d, dq_d, ddq_d)) {
        return API_NAME(refuse_inputs)(state, t, q, dq, q_d, dq_d, ddq_d, tau_out);
    }
    switch (state->controller) {
#define API_LAW_CASE(id, kernel)                                                             \
    case id:                                                                                 \
        kernel##_law(q, dq, q_d, dq_d, ddq_d, state->W_hat, state->Delta_hat, API_NAME(k),   \
                     state->tau, state->u_c, state->f_hat, state->dW_hat,                    \
                     state->dDelta_hat);                                                     \
        break;
    API_CONTROLLERS(API_LAW_CASE)
#undef API_LAW_CASE
    default:
        state->derivative_valid = 0u;
        tau_out[0] = 0;
        tau_out[1] = 0;
        return API_CONST(ERR_ARGUMENT);
    }
    /* A non-finite derivative with a finite torque is caught by the step, which then
     * returns ERR_NONFINITE_OUTPUT and commits nothing. */
    /* tau = tau0 - f_hat + u_c (8) adds u_c and f_hat into tau, so a NaN or an infinity in
     * either reaches tau (inf - inf is NaN): the sum of tau covers all three. */
    if (!API_NAME(finite)(state->tau[0] + state->tau[1])) {       /* see API_NAME(sum) */
        API_NAME(clear_outputs)(state);
        tau_out[0] = 0;
        tau_out[1] = 0;
        return API_CONST(ERR_NONFINITE_OUTPUT);
    }
#ifdef API_TAU_MAX
    API_NAME(saturate)(state);
#endif
    state->t = t;
    state->derivative_valid = 1u;
    tau_out[0] = state->tau[0];
    tau_out[1] = state->tau[1];
    return API_CONST(OK);
}

API_NAME(status) API_NAME(step)(API_NAME(state) *state, api_real h)
{
    api_real W_next[API_CONST(W_HAT_SIZE)], Delta_next[API_CONST(DELTA_HAT_SIZE)];
    uint32_t adapts_delta = 1u;
    if (state == NULL || !API_NAME(valid_period)(h)) {
        return API_CONST(ERR_ARGUMENT);
    }
    if (!state->derivative_valid) {
        return API_NAME(known)(state->controller) ? API_CONST(ERR_NO_TORQUE)
                                                  : API_CONST(ERR_ARGUMENT);
    }
    state->derivative_valid = 0u;
    if (h != state->h) {           /* (I + h L)^-1 for a new period */
        state->h = 0;
        switch (state->controller) {
#define API_LEAKAGE_CASE(id, kernel)                                                         \
        case id:                                                                             \
            kernel##_leakage(&h, API_NAME(k), state->S_W, state->S_Delta);                   \
            break;
        API_CONTROLLERS(API_LEAKAGE_CASE)
#undef API_LEAKAGE_CASE
        default:
            return API_CONST(ERR_ARGUMENT);
        }
        if (API_NAME(any_nonfinite)(state->S_W, API_CONST(S_W_SIZE))
            | API_NAME(any_nonfinite)(state->S_Delta, API_CONST(S_DELTA_SIZE))) {
            return API_CONST(ERR_NONFINITE_OUTPUT);
        }
        state->h = h;
    }
    switch (state->controller) {
#define API_UPDATE_CASE(id, kernel)                                                          \
    case id:                                                                                 \
        kernel##_update(&h, state->W_hat, state->Delta_hat, state->dW_hat, state->dDelta_hat, \
                        state->S_W, state->S_Delta, W_next, Delta_next);                     \
        adapts_delta = kernel##_ADAPTS_DELTA;                                                \
        break;
    API_CONTROLLERS(API_UPDATE_CASE)
#undef API_UPDATE_CASE
    default:
        return API_CONST(ERR_ARGUMENT);
    }
    if (!API_NAME(finite)(API_NAME(sum)(W_next, API_CONST(W_HAT_SIZE))
                          + (adapts_delta ? API_NAME(sum)(Delta_next, API_CONST(DELTA_HAT_SIZE))
                                          : 0))) {
        return API_CONST(ERR_NONFINITE_OUTPUT);
    }
    API_NAME(copy)(state->W_hat, W_next, API_CONST(W_HAT_SIZE));
    if (adapts_delta) {
        API_NAME(copy)(state->Delta_hat, Delta_next, API_CONST(DELTA_HAT_SIZE));
    }
    return API_CONST(OK);
}

const char *API_NAME(status_string)(API_NAME(status) status)
{
    switch ((int)status) {
#define API_STATUS_CASE(code, text)                                                          \
    case code:                                                                               \
        return text;
    API_STATUS_TEXTS(API_STATUS_CASE)
#undef API_STATUS_CASE
    default:
        return "unknown status";
    }
}
