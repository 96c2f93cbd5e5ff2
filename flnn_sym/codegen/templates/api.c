/* api.c -- the API of <prefix>.h over the internal kernels of <prefix>_kernels.h.
 *
 * Plain C, the same for every scenario, controller set, prefix and real type: flnn-sym
 * writes it into <prefix>.c after `#include "<prefix>_config.h"`, the header that holds what
 * changes (the names, the controllers, the design constants, the status texts, the limits).
 * To compile or lint it on its own, include a configuration header first:
 *
 *     gcc -std=c99 -Wall -Wextra -Wpedantic -include DIR/<prefix>_config.h -I DIR -c api.c
 *
 * Names it takes from the configuration header:
 *   API_NAME(x)         the prefixed lower-case name: API_NAME(init) is <prefix>_init
 *   API_CONST(X)        the prefixed upper-case name: API_CONST(OK) is <PREFIX>_OK
 *   API_KERNELS         the internal kernels (static functions), as a "..." string
 *   API_CONTROLLERS(X)  X(id, kernel) for each controller: its constant and the stem of its
 *                       kernels kernel##_law, kernel##_leakage, kernel##_update, of its
 *                       initial weights kernel##_W_hat0, kernel##_Delta_hat0, of
 *                       kernel##_ADAPTS_DELTA (0: its step keeps Delta_hat, which is zero)
 *                       and of kernel##_UNIFORM_STEP (1: its step is z + s dz with one s
 *                       per block, S_W[0] and S_Delta[0])
 *   API_STATUS_TEXTS(X) X(code, text) for each status code
 *   API_LATCHING(X)     X(code) for each status code that latches a fault
 *   API_NAME(k)         the design constants (static const)
 *   API_DESIGN_BYTES    the 32 bytes of the design's SHA-256, as an initializer
 *   API_Q_MAX_BITS, API_DQ_MAX_BITS, API_DDQ_MAX_BITS, API_H_MAX_BITS
 *                       the bits of the limits of <prefix>.h, as integer constants
 *   API_TAU_MAX         (optional) the torque limits, {T1, T2}
 * and from <prefix>.h: the types, API_CONST(REAL_BITS) (32 or 64), the sizes, the version.
 */
#ifndef API_CONFIG
#error "api.c is compiled over a configuration header: include <prefix>_config.h first"
#endif

#include <math.h>
#include <stdint.h>
#include <string.h>

/* The arithmetic must be IEEE 754 as written. GCC announces each flag that lets it rewrite
 * the arithmetic; clang only -ffast-math as a whole (its parts are caught by the self-test
 * of API_NAME(init), API_NAME(ieee_arithmetic) below). */
#if defined(__FAST_MATH__) || defined(__ASSOCIATIVE_MATH__) || defined(__RECIPROCAL_MATH__) \
    || defined(__NO_SIGNED_ZEROS__)
#error "the controller library is written for IEEE 754 arithmetic: do not use -ffast-math, -Ofast, -funsafe-math-optimizations, -fassociative-math, -freciprocal-math or -fno-signed-zeros (-ffinite-math-only alone is harmless: the checks read the bits)"
#endif

typedef API_NAME(real) api_real;
typedef API_NAME(status) api_status;

/* The internal kernels: static functions of this compile unit only. */
#include API_KERNELS

/* Numbers as bits: an IEEE 754 number is a NaN or an infinity exactly when its exponent bits
 * are all ones, and for non-negative numbers the order of the bit patterns (as unsigned
 * integers) is the order of the numbers, with every NaN and infinity above every finite
 * number. Every check below is integer arithmetic on these bits, so no floating-point flag
 * (-ffinite-math-only, -fno-honor-nans, -fno-honor-infinities) can remove it; a fixed-size
 * memcpy reads the bits (the defined way in C99). */
#if API_CONST(REAL_BITS) == 32
typedef uint32_t api_bits;
#define API_EXPONENT_MASK UINT32_C(0x7F800000)
#define API_MAGNITUDE_MASK UINT32_C(0x7FFFFFFF)
#define API_FIVE_THIRDS_BITS UINT32_C(0x3FD55555)      /* 5 / 3, correctly rounded */
#define API_TENTH_BITS UINT32_C(0x3DCCCCCD)            /* 0.1 */
#define API_TENTH ((api_real)0.1f)
#define API_BIG ((api_real)33554432.0f)                /* 2^25: ulp 4 */
#else
typedef uint64_t api_bits;
#define API_EXPONENT_MASK UINT64_C(0x7FF0000000000000)
#define API_MAGNITUDE_MASK UINT64_C(0x7FFFFFFFFFFFFFFF)
#define API_FIVE_THIRDS_BITS UINT64_C(0x3FFAAAAAAAAAAAAB)
#define API_TENTH_BITS UINT64_C(0x3FB999999999999A)
#define API_TENTH ((api_real)0.1)
#define API_BIG ((api_real)18014398509481984.0)       /* 2^54: ulp 4 */
#endif
#define API_SIGN_BIT (API_MAGNITUDE_MASK ^ (api_bits)~(api_bits)0)
#define API_TOP_BIT(acc) ((uint32_t)((acc) >> (API_CONST(REAL_BITS) - 1)))
#define API_REAL_BYTES (API_CONST(REAL_BITS) / 8)

/* Loops over the fixed-size arrays are unrolled where the compiler allows it (GCC and Clang
 * read `#pragma GCC unroll`; other compilers see nothing). API_UNROLL_SCALAR marks the loops
 * a vector unit runs better as loops (the compiler vectorizes them): they are unrolled on
 * targets without one only (a Cortex-M4: no loop counter, no branch per number). */
#if defined(__SSE2__) || defined(__ARM_NEON) || defined(__ARM_FEATURE_MVE) \
    || defined(__ALTIVEC__) || defined(__riscv_vector)
#define API_VECTOR_TARGET 1
#endif
#if defined(__GNUC__)
#define API_UNROLL _Pragma("GCC unroll 32")
#define API_COLD __attribute__((cold, noinline))
#else
#define API_UNROLL
#define API_COLD
#endif
#if defined(__GNUC__) && !defined(API_VECTOR_TARGET)
#define API_UNROLL_SCALAR _Pragma("GCC unroll 32")
#else
#define API_UNROLL_SCALAR
#endif

static api_bits API_NAME(bits)(api_real x)
{
    api_bits bits;
    memcpy(&bits, &x, sizeof bits);
    return bits;
}

static api_real API_NAME(from_bits)(api_bits bits)
{
    api_real x;
    memcpy(&x, &bits, sizeof x);
    return x;
}

/* The bits of |x| (one register move once compiled; loops over it vectorize). */
static api_bits API_NAME(magnitude)(api_real x)
{
    return API_NAME(bits)(x) & API_MAGNITUDE_MASK;
}

/* The checks accumulate m + (SIGN - 1 - bound) with OR: for a magnitude m (top bit clear)
 * the sum has its top bit set exactly when m > bound, and it cannot wrap. Integer additions
 * and ORs only, branch-free (the cost does not depend on the data) and vectorizable. */
#define API_ABOVE(bound_bits) (API_SIGN_BIT - 1u - (bound_bits))
#define API_NONFINITE (API_SIGN_BIT - API_EXPONENT_MASK)

/* 1 when some x[i] is a NaN or an infinity (exactly: bit by bit). */
static uint32_t API_NAME(any_nonfinite)(const api_real *x, uint32_t n)
{
    api_bits acc = 0u;
    uint32_t i;
    API_UNROLL
    for (i = 0; i < n; ++i) {
        acc |= API_NAME(magnitude)(x[i]) + API_NONFINITE;
    }
    return API_TOP_BIT(acc);
}

/* 1 when some x[i] has its sign bit set: below zero, or -0 (which the library never
 * stores: it keeps +0 for it). */
static uint32_t API_NAME(any_sign)(const api_real *x, uint32_t n)
{
    api_bits acc = 0u;
    uint32_t i;
    API_UNROLL
    for (i = 0; i < n; ++i) {
        acc |= API_NAME(bits)(x[i]);
    }
    return API_TOP_BIT(acc);
}

/* The sum of x[0 .. n-1] (n >= 1) in four interleaved partial sums (short dependency
 * chains, which a vector unit keeps in its lanes): a NaN or an infinity when some x[i] is
 * one, since IEEE 754 arithmetic propagates them (and the flags that would let a compiler
 * reassociate them away are refused, see API_NAME(ieee_arithmetic)), or when the sum
 * overflows (numbers near the largest one: a result to refuse as well). One addition per
 * number and one bit test (API_NAME(finite)) check what the step commits. */
static api_real API_NAME(sum)(const api_real *x, uint32_t n)
{
    api_real s0 = x[0], s1, s2, s3;
    uint32_t i;
    if (n < 4u) {
        for (i = 1; i < n; ++i) {
            s0 += x[i];
        }
        return s0;
    }
    s1 = x[1];
    s2 = x[2];
    s3 = x[3];
    API_UNROLL_SCALAR
    for (i = 4; i + 3 < n; i += 4) {
        s0 += x[i];
        s1 += x[i + 1];
        s2 += x[i + 2];
        s3 += x[i + 3];
    }
    API_UNROLL_SCALAR
    for (; i < n; ++i) {
        s0 += x[i];
    }
    return (s0 + s1) + (s2 + s3);
}

static uint32_t API_NAME(finite)(api_real x)
{
    return (uint32_t)(API_NAME(magnitude)(x) < API_EXPONENT_MASK);
}

/* 1 when some x[i] is not zero (either sign), or when some is below zero. */
static uint32_t API_NAME(weights_out_of_range)(const api_real *x, uint32_t n,
                                               uint32_t adapts_delta)
{
    api_bits nonzero = 0u, negative = 0u;
    uint32_t i;
    for (i = 0; i < n; ++i) {
        api_bits b = API_NAME(bits)(x[i]);
        nonzero |= b & API_MAGNITUDE_MASK;
        negative |= (b & API_MAGNITUDE_MASK) != 0u ? (b & API_SIGN_BIT) : 0u;
    }
    return adapts_delta ? (uint32_t)(negative != 0u) : (uint32_t)(nonzero != 0u);
}

/* The time and the signals of a torque call (see PLAUSIBILITY LIMITS in <prefix>.h): 1 when
 * one is refused. One accumulator for the eleven numbers, one comparison for the order of
 * the times (finite numbers by then, or refused anyway). */
static uint32_t API_NAME(inputs_refused)(const API_NAME(state) *state, api_real t,
                                         const api_real q[2], const api_real dq[2],
                                         const api_real q_d[2], const api_real dq_d[2],
                                         const api_real ddq_d[2])
{
    const api_bits q_off = API_ABOVE(API_Q_MAX_BITS), dq_off = API_ABOVE(API_DQ_MAX_BITS);
    const api_bits ddq_off = API_ABOVE(API_DDQ_MAX_BITS);
    api_bits acc = API_NAME(magnitude)(t) + API_NONFINITE;
    uint32_t i;
    API_UNROLL_SCALAR
    for (i = 0; i < 2; ++i) {
        acc |= (API_NAME(magnitude)(q[i]) + q_off) | (API_NAME(magnitude)(q_d[i]) + q_off)
               | (API_NAME(magnitude)(dq[i]) + dq_off) | (API_NAME(magnitude)(dq_d[i]) + dq_off)
               | (API_NAME(magnitude)(ddq_d[i]) + ddq_off);
    }
    return API_TOP_BIT(acc) | (state->time_valid & (uint32_t)(t < state->t));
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

/* The controller's kernel##_ADAPTS_DELTA, or 2 for a controller this library lacks. */
#define API_ADAPTS_CASE(id, kernel) case id: return kernel##_ADAPTS_DELTA;

static uint32_t API_NAME(adapts_delta)(uint32_t controller)
{
    switch (controller) {
    API_CONTROLLERS(API_ADAPTS_CASE)
    default:
        return 2u;
    }
}

static uint32_t API_NAME(known)(uint32_t controller)
{
    return (uint32_t)(API_NAME(adapts_delta)(controller) != 2u);
}

/* 1 when the arithmetic is IEEE 754 as written: each line is an identity that IEEE
 * arithmetic breaks and that one of the refused flags lets a compiler assume. The operands
 * are volatile, so that only the flags, not constant folding, decide. */
static uint32_t API_NAME(ieee_arithmetic)(void)
{
    volatile api_real five = 5, big = API_BIG, one = 1, zero = 0;
    const api_real x = five, b = big, u = one, z = -zero;
    uint32_t ok = (uint32_t)(API_NAME(bits)(x / (api_real)3) == API_FIVE_THIRDS_BITS);
    ok &= (uint32_t)(API_NAME(bits)((b + u) - b) == 0u);      /* reassociation */
    ok &= (uint32_t)(API_NAME(bits)(z + (api_real)0) == 0u);   /* -0 + 0 is +0 */
    ok &= (uint32_t)(API_NAME(bits)(u * API_TENTH) == API_TENTH_BITS);   /* the constant */
    return ok;
}

static const uint8_t API_NAME(design_bytes)[32] = API_DESIGN_BYTES;

api_status API_NAME(init)(API_NAME(state) *state, API_NAME(controller) controller)
{
    if (state == NULL || !API_NAME(known)(controller)) {
        return API_CONST(ERR_ARGUMENT);
    }
    if (!API_NAME(ieee_arithmetic)()) {
        return API_CONST(ERR_BUILD);
    }
    memset(state, 0, sizeof *state);     /* every byte, so that a copy is deterministic */
    switch (controller) {
#define API_INIT_CASE(id, kernel)                                                            \
    case id:                                                                                 \
        API_NAME(copy)(state->W_hat, kernel##_W_hat0, API_CONST(W_HAT_SIZE));                \
        API_NAME(copy)(state->Delta_hat, kernel##_Delta_hat0, API_CONST(DELTA_HAT_SIZE));    \
        break;
    API_CONTROLLERS(API_INIT_CASE)
#undef API_INIT_CASE
    default:
        break;
    }
    state->library_version = API_CONST(VERSION_NUMBER);
    state->controller = controller;
    memcpy(state->design_sha256, API_NAME(design_bytes), sizeof state->design_sha256);
    return API_CONST(OK);
}

/* Delta_hat as the state holds it: -0 becomes +0 (the same number; the step's check reads
 * the sign bit). */
static void API_NAME(copy_bounds)(api_real *dst, const api_real *src)
{
    uint32_t i;
    for (i = 0; i < API_CONST(DELTA_HAT_SIZE); ++i) {
        dst[i] = API_NAME(magnitude)(src[i]) == 0u ? (api_real)0 : src[i];
    }
}

api_status API_NAME(set_weights)(API_NAME(state) *state,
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
    if (API_NAME(weights_out_of_range)(Delta_hat, API_CONST(DELTA_HAT_SIZE),
                                       API_NAME(adapts_delta)(state->controller))) {
        return API_CONST(ERR_WEIGHT_RANGE);
    }
    API_NAME(copy)(state->W_hat, W_hat, API_CONST(W_HAT_SIZE));
    API_NAME(copy_bounds)(state->Delta_hat, Delta_hat);
    state->derivative_valid = 0u;
    return API_CONST(OK);
}

/* The last torque and its derivative forgotten: a step needs a new torque. */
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

api_status API_NAME(reset)(API_NAME(state) *state)
{
    if (state == NULL || !API_NAME(known)(state->controller)) {
        return API_CONST(ERR_ARGUMENT);
    }
    API_NAME(clear_outputs)(state);
    state->fault = 0u;
    state->time_valid = 0u;
    return API_CONST(OK);
}

/* A fault: latched in the state, the last torque forgotten. */
static api_status API_NAME(latch)(API_NAME(state) *state, api_status status)
{
    API_NAME(clear_outputs)(state);
    state->fault = (uint32_t)status;
    return status;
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

/* The error path of a torque whose state is latched or unusable or whose inputs were
 * refused: which status, latched, and the zero outputs. Out of line and cold (GCC, Clang),
 * off the real-time path. */
static API_COLD api_status API_NAME(refuse_torque)(
    API_NAME(state) *state, api_real t, const api_real q[2], const api_real dq[2],
    const api_real q_d[2], const api_real dq_d[2], const api_real ddq_d[2], api_real tau_out[2])
{
    const api_bits dq_off = API_ABOVE(API_DQ_MAX_BITS);
    api_status status = API_CONST(ERR_INPUT_RANGE);
    api_bits speed = 0u;
    uint32_t i;
    tau_out[0] = 0;
    tau_out[1] = 0;
    if (!API_NAME(known)(state->controller)) {
        return API_CONST(ERR_ARGUMENT);
    }
    if (state->fault != 0u) {
        return API_CONST(ERR_FAULT_LATCHED);
    }
    for (i = 0; i < 2; ++i) {
        speed |= (API_NAME(magnitude)(dq[i]) + dq_off) | (API_NAME(magnitude)(dq_d[i]) + dq_off);
    }
    if (API_NAME(any_nonfinite)(q, 2) | API_NAME(any_nonfinite)(dq, 2)
        | API_NAME(any_nonfinite)(q_d, 2) | API_NAME(any_nonfinite)(dq_d, 2)
        | API_NAME(any_nonfinite)(ddq_d, 2)) {
        status = API_CONST(ERR_NONFINITE_INPUT);
    }
    else if (API_NAME(any_nonfinite)(&t, 1) | (state->time_valid & (uint32_t)(t < state->t))) {
        status = API_CONST(ERR_TIME);
    }
    else if (API_TOP_BIT(speed)) {
        status = API_CONST(ERR_SPEED_RANGE);
    }
    return API_NAME(latch)(state, status);
}

static API_COLD api_status API_NAME(refuse_output)(API_NAME(state) *state, api_real tau_out[2])
{
    tau_out[0] = 0;
    tau_out[1] = 0;
    return API_NAME(latch)(state, API_CONST(ERR_NONFINITE_OUTPUT));
}

api_status API_NAME(torque)(API_NAME(state) *state, api_real t, const api_real q[2],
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
    if ((state->fault | API_NAME(inputs_refused)(state, t, q, dq, q_d, dq_d, ddq_d)) != 0u) {
        return API_NAME(refuse_torque)(state, t, q, dq, q_d, dq_d, ddq_d, tau_out);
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
        return API_NAME(refuse_torque)(state, t, q, dq, q_d, dq_d, ddq_d, tau_out);
    }
    /* tau, u_c and f_hat summed (see API_NAME(sum)): a non-finite one makes the sum
     * non-finite. A non-finite derivative with a finite torque is the step's to refuse. */
    if (!API_NAME(finite)(((state->tau[0] + state->tau[1]) + (state->u_c[0] + state->u_c[1]))
                          + (state->f_hat[0] + state->f_hat[1]))) {
        return API_NAME(refuse_output)(state, tau_out);
    }
#ifdef API_TAU_MAX
    API_NAME(saturate)(state);
#endif
    state->t = t;
    state->time_valid = 1u;
    state->derivative_valid = 1u;
    tau_out[0] = state->tau[0];
    tau_out[1] = state->tau[1];
    return API_CONST(OK);
}

/* The error path of a step: latched or unusable state, no torque, a period refused, or
 * (API_CONST(OK)) a new period whose (I + h L)^-1 it computes. Out of line: a fixed-rate
 * loop comes here once. */
static API_COLD api_status API_NAME(prepare_step)(API_NAME(state) *state, api_real h)
{
    const api_bits bits = API_NAME(bits)(h);
    if (!API_NAME(known)(state->controller)) {
        return API_CONST(ERR_ARGUMENT);
    }
    if (state->fault != 0u) {
        return API_CONST(ERR_FAULT_LATCHED);
    }
    if (bits - 1u >= API_H_MAX_BITS) {          /* not in (0, h_max]: NaN, <= 0, > h_max */
        return API_NAME(latch)(state, API_CONST(ERR_PERIOD));
    }
    if (!state->derivative_valid) {
        return API_CONST(ERR_NO_TORQUE);
    }
    if (bits != API_NAME(bits)(state->h)) {       /* (I + h L)^-1 for a new period */
        switch (state->controller) {
#define API_LEAKAGE_CASE(id, kernel)                                                         \
        case id:                                                                             \
            kernel##_leakage(&h, API_NAME(k), state->S_W, state->S_Delta);                   \
            break;
        API_CONTROLLERS(API_LEAKAGE_CASE)
#undef API_LEAKAGE_CASE
        default:
            break;
        }
        state->h = API_NAME(any_nonfinite)(state->S_W, API_CONST(S_W_SIZE))
                   | API_NAME(any_nonfinite)(state->S_Delta, API_CONST(S_DELTA_SIZE))
                   ? (api_real)0 : h;
        if (API_NAME(bits)(state->h) == 0u) {
            return API_NAME(latch)(state, API_CONST(ERR_NONFINITE_OUTPUT));
        }
    }
    return API_CONST(OK);
}

/* The step z + s dz of a leakage h (I + h L)^-1 that is one number s per block (a diagonal F
 * and Gamma with equal entries): the update kernel's operations as a loop, which compilers
 * vectorize. */
static void API_NAME(uniform_step)(api_real *restrict next, const API_NAME(state) *state,
                                   uint32_t adapts_delta)
{
    const api_real s_w = state->S_W[0], s_delta = state->S_Delta[0];
    uint32_t i;
    API_UNROLL_SCALAR
    for (i = 0; i < API_CONST(W_HAT_SIZE); ++i) {
        next[i] = state->W_hat[i] + s_w * state->dW_hat[i];
    }
    if (adapts_delta) {
        API_UNROLL_SCALAR
        for (i = 0; i < API_CONST(DELTA_HAT_SIZE); ++i) {
            next[API_CONST(W_HAT_SIZE) + i] = state->Delta_hat[i] + s_delta * state->dDelta_hat[i];
        }
    }
}

/* Commit W_hat (and, when it is stepped, Delta_hat) of `next`: their sum finite (see
 * API_NAME(sum)) and Delta_hat >= 0 by its sign bits, or a latched fault and nothing
 * committed. */
static api_status API_NAME(commit)(API_NAME(state) *state, const api_real *next,
                                   uint32_t adapts_delta)
{
    const uint32_t n = API_CONST(W_HAT_SIZE) + (adapts_delta ? API_CONST(DELTA_HAT_SIZE) : 0u);
    if ((API_NAME(finite)(API_NAME(sum)(next, n)) ^ 1u)
        | (adapts_delta ? API_NAME(any_sign)(next + API_CONST(W_HAT_SIZE),
                                             API_CONST(DELTA_HAT_SIZE)) : 0u)) {
        return API_NAME(latch)(state, API_CONST(ERR_NONFINITE_OUTPUT));
    }
    API_NAME(copy)(state->W_hat, next, API_CONST(W_HAT_SIZE));
    if (adapts_delta) {
        API_NAME(copy)(state->Delta_hat, next + API_CONST(W_HAT_SIZE), API_CONST(DELTA_HAT_SIZE));
    }
    state->derivative_valid = 0u;
    return API_CONST(OK);
}

api_status API_NAME(step)(API_NAME(state) *state, api_real h)
{
    api_real next[API_CONST(W_HAT_SIZE) + API_CONST(DELTA_HAT_SIZE)];  /* W_hat, Delta_hat */
    if (state == NULL) {
        return API_CONST(ERR_ARGUMENT);
    }
    /* One test on the real-time path: no fault, a torque to step, a period in (0, h_max]
     * and the period of the cache. */
    if ((state->fault | (state->derivative_valid ^ 1u)
         | (uint32_t)(API_NAME(bits)(h) - 1u >= API_H_MAX_BITS)
         | (uint32_t)(API_NAME(bits)(h) != API_NAME(bits)(state->h))) != 0u) {
        api_status status = API_NAME(prepare_step)(state, h);
        if (status != API_CONST(OK)) {
            return status;
        }
    }
    switch (state->controller) {
#define API_UPDATE_CASE(id, kernel)                                                          \
    case id:                                                                                 \
        if (kernel##_UNIFORM_STEP) {                                                         \
            API_NAME(uniform_step)(next, state, kernel##_ADAPTS_DELTA);                      \
        }                                                                                    \
        else {                                                                               \
            kernel##_update(&h, state->W_hat, state->Delta_hat, state->dW_hat,               \
                            state->dDelta_hat, state->S_W, state->S_Delta, next,             \
                            next + API_CONST(W_HAT_SIZE));                                   \
        }                                                                                    \
        return API_NAME(commit)(state, next, kernel##_ADAPTS_DELTA);
    API_CONTROLLERS(API_UPDATE_CASE)
#undef API_UPDATE_CASE
    default:
        return API_CONST(ERR_ARGUMENT);
    }
}

/* ---------------------------------------------------------------- save and restore
 * The image (see PERSISTENCE in <prefix>.h), little-endian byte by byte, so that it does not
 * depend on the machine:
 *     0  magic "FLNS"          4  format (1), 16 bits   6  API_CONST(REAL_BITS), 16 bits
 *     8  library version      12  controller           16  design SHA-256 (32 bytes)
 *    48  fault                52  zero (reserved)      56  W_hat, Delta_hat, t (the bits of
 *                                                          each number)
 *     API_CONST(IMAGE_SIZE) - 4: CRC-32 of the bytes before it (reflected polynomial
 *                                0xEDB88320, as zlib's crc32). */
#define API_IMAGE_FORMAT 1u
#define API_IMAGE_REALS (API_CONST(W_HAT_SIZE) + API_CONST(DELTA_HAT_SIZE) + 1)
#define API_IMAGE_CRC (56 + API_REAL_BYTES * API_IMAGE_REALS)

typedef char api_image_size_agrees[API_CONST(IMAGE_SIZE) == API_IMAGE_CRC + 4 ? 1 : -1];

static const uint8_t API_NAME(image_magic)[4] = {0x46u, 0x4Cu, 0x4Eu, 0x53u};  /* "FLNS" */

static uint32_t API_NAME(crc32)(const uint8_t *bytes, uint32_t n)
{
    uint32_t crc = 0xFFFFFFFFu, i, bit;
    for (i = 0; i < n; ++i) {
        crc ^= bytes[i];
        for (bit = 0; bit < 8u; ++bit) {
            crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
        }
    }
    return crc ^ 0xFFFFFFFFu;
}

static void API_NAME(put32)(uint8_t *out, uint32_t value)
{
    out[0] = (uint8_t)(value & 0xFFu);
    out[1] = (uint8_t)((value >> 8) & 0xFFu);
    out[2] = (uint8_t)((value >> 16) & 0xFFu);
    out[3] = (uint8_t)((value >> 24) & 0xFFu);
}

static uint32_t API_NAME(get32)(const uint8_t *in)
{
    return (uint32_t)in[0] | ((uint32_t)in[1] << 8) | ((uint32_t)in[2] << 16)
           | ((uint32_t)in[3] << 24);
}

static void API_NAME(put_real)(uint8_t *out, api_real x)
{
    api_bits bits = API_NAME(bits)(x);
    uint32_t i;
    for (i = 0; i < API_REAL_BYTES; ++i) {
        out[i] = (uint8_t)(bits & 0xFFu);
        bits >>= 8;
    }
}

static api_real API_NAME(get_real)(const uint8_t *in)
{
    api_bits bits = 0u;
    uint32_t i;
    for (i = API_REAL_BYTES; i > 0u; --i) {
        bits = (api_bits)(bits << 8) | in[i - 1u];
    }
    return API_NAME(from_bits)(bits);
}

/* 1 when a[0 .. n-1] and b[0 .. n-1] are the same bytes (memcmp, without a call to libc). */
static uint32_t API_NAME(same_bytes)(const uint8_t *a, const uint8_t *b, uint32_t n)
{
    uint32_t i, differ = 0u;
    for (i = 0; i < n; ++i) {
        differ |= (uint32_t)(a[i] ^ b[i]);
    }
    return (uint32_t)(differ == 0u);
}

#define API_LATCHING_CASE(code) case code:

static uint32_t API_NAME(latching)(uint32_t fault)
{
    switch (fault) {
    case 0:
    API_LATCHING(API_LATCHING_CASE)
        return 1u;
    default:
        return 0u;
    }
}

api_status API_NAME(save)(const API_NAME(state) *state, uint8_t *image, size_t size)
{
    uint32_t i;
    uint8_t *out;
    if (state == NULL || image == NULL || size < (size_t)API_CONST(IMAGE_SIZE)
        || !API_NAME(known)(state->controller)) {
        return API_CONST(ERR_ARGUMENT);
    }
    memcpy(image, API_NAME(image_magic), 4);
    image[4] = (uint8_t)API_IMAGE_FORMAT;
    image[5] = 0u;
    image[6] = (uint8_t)API_CONST(REAL_BITS);
    image[7] = 0u;
    API_NAME(put32)(image + 8, API_CONST(VERSION_NUMBER));
    API_NAME(put32)(image + 12, state->controller);
    memcpy(image + 16, API_NAME(design_bytes), 32);
    API_NAME(put32)(image + 48, state->fault);
    API_NAME(put32)(image + 52, 0u);
    out = image + 56;
    for (i = 0; i < API_CONST(W_HAT_SIZE); ++i, out += API_REAL_BYTES) {
        API_NAME(put_real)(out, state->W_hat[i]);
    }
    for (i = 0; i < API_CONST(DELTA_HAT_SIZE); ++i, out += API_REAL_BYTES) {
        API_NAME(put_real)(out, state->Delta_hat[i]);
    }
    API_NAME(put_real)(out, state->t);
    API_NAME(put32)(image + API_IMAGE_CRC, API_NAME(crc32)(image, API_IMAGE_CRC));
    return API_CONST(OK);
}

api_status API_NAME(restore)(API_NAME(state) *state, const uint8_t *image, size_t size)
{
    api_real W_hat[API_CONST(W_HAT_SIZE)], Delta_hat[API_CONST(DELTA_HAT_SIZE)], t;
    uint32_t controller, fault, i, adapts, invalid;
    api_status status;
    const uint8_t *in;
    if (state == NULL || image == NULL) {
        return API_CONST(ERR_ARGUMENT);
    }
    if (size < (size_t)API_CONST(IMAGE_SIZE)
        || !API_NAME(same_bytes)(image, API_NAME(image_magic), 4)
        || API_NAME(get32)(image + API_IMAGE_CRC) != API_NAME(crc32)(image, API_IMAGE_CRC)) {
        return API_CONST(ERR_IMAGE);          /* not an image, truncated or corrupted */
    }
    controller = API_NAME(get32)(image + 12);
    adapts = API_NAME(adapts_delta)(controller);
    if (image[4] != API_IMAGE_FORMAT || image[5] != 0u || image[6] != API_CONST(REAL_BITS)
        || image[7] != 0u || API_NAME(get32)(image + 8) != API_CONST(VERSION_NUMBER)
        || !API_NAME(same_bytes)(image + 16, API_NAME(design_bytes), 32) || adapts == 2u) {
        return API_CONST(ERR_IMAGE_FOREIGN);  /* another version, design, controller set */
    }
    fault = API_NAME(get32)(image + 48);
    in = image + 56;
    for (i = 0; i < API_CONST(W_HAT_SIZE); ++i, in += API_REAL_BYTES) {
        W_hat[i] = API_NAME(get_real)(in);
    }
    for (i = 0; i < API_CONST(DELTA_HAT_SIZE); ++i, in += API_REAL_BYTES) {
        Delta_hat[i] = API_NAME(get_real)(in);
    }
    t = API_NAME(get_real)(in);
    invalid = (API_NAME(latching)(fault) ^ 1u) | (uint32_t)(API_NAME(get32)(image + 52) != 0u)
              | API_NAME(any_nonfinite)(W_hat, API_CONST(W_HAT_SIZE))
              | API_NAME(any_nonfinite)(Delta_hat, API_CONST(DELTA_HAT_SIZE))
              | API_NAME(any_nonfinite)(&t, 1)
              | API_NAME(weights_out_of_range)(Delta_hat, API_CONST(DELTA_HAT_SIZE), adapts);
    if (invalid) {
        return API_CONST(ERR_IMAGE);          /* a valid CRC over invalid content */
    }
    status = API_NAME(init)(state, controller);
    if (status != API_CONST(OK)) {
        return status;
    }
    API_NAME(copy)(state->W_hat, W_hat, API_CONST(W_HAT_SIZE));
    API_NAME(copy_bounds)(state->Delta_hat, Delta_hat);
    state->fault = fault;
    state->t = t;
    return API_CONST(OK);
}

const char *API_NAME(status_string)(api_status status)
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

uint32_t API_NAME(version_number)(void)
{
    return API_CONST(VERSION_NUMBER);
}

const char *API_NAME(design_sha256)(void)
{
    return API_CONST(DESIGN_SHA256);
}
