/* Interval Taylor-mode automatic differentiation of a CasADi SX instruction list.
 *
 * enc_taylor() computes, for the ODE x' = f(t, x) given as a straight-line program
 * (the instruction list of a casadi.Function (t, s) -> (ds, g)), the Taylor coefficients
 * x_[0..K] of the solution through an interval box X at an interval time t, the Taylor
 * coefficients g_[0..K] of the extra outputs g(t, x(t)) along it and, on request, the
 * gradients of every x_[k] with respect to x(t0) (forward mode). Every value is an interval
 * that contains the exact real result for every point of the input box:
 *
 *  - + - * / sqrt are IEEE 754 operations, correctly rounded to nearest: one nextafter()
 *    outward per operation encloses the exact result;
 *  - exp, sin, cos come from libm and are widened by ENC_LIBM_REL (relative, exp) and
 *    ENC_LIBM_ABS (absolute, sin and cos), bounds checked on the machine against mpmath
 *    by the Python side before any result is called proved;
 *  - a non-smooth operation (|a| or a branch whose condition is undecided on the box,
 *    sqrt or division at an interval holding 0) has no Taylor coefficients of order >= 1
 *    there: its coefficients become non-finite, the first instruction that made them so is
 *    reported in *bad, and the caller takes a lower-order step.
 *
 * Compiled with the package's flags (never -ffast-math): nothing here depends on the
 * rounding mode other than round to nearest.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#ifndef ENC_LIBM_ABS
#error "ENC_LIBM_ABS must be defined"
#endif
#ifndef ENC_LIBM_REL
#error "ENC_LIBM_REL must be defined"
#endif
#ifndef ENC_LIBM_MAX_ARG
#error "ENC_LIBM_MAX_ARG must be defined"
#endif

enum {
    ENC_CONST = 0, ENC_T = 1, ENC_X = 2, ENC_ADD = 3, ENC_SUB = 4, ENC_MUL = 5, ENC_DIV = 6,
    ENC_NEG = 7, ENC_TWICE = 8, ENC_SQ = 9, ENC_INV = 10, ENC_EXP = 11, ENC_SIN = 12,
    ENC_COS = 13, ENC_SQRT = 14, ENC_FABS = 15, ENC_LT = 16, ENC_LE = 17, ENC_NOT = 18,
    ENC_IF_ELSE_ZERO = 19, ENC_TANH = 20
};

typedef struct { double lo, hi; } iv;

static const double SUBNORMAL = 4.9406564584124654e-324;

/* One step outward past a result of a correctly rounded operation. For a normal r the exact
 * result v has |v - r| <= ulp(r)/2; d = |r| 2^-52 >= ulp(r) is exact, and r - d rounds to at
 * most r - ulp(r)/2 <= v (the rounding of r - d moves it by at most half the spacing there,
 * which is at most ulp(r)). Subnormal and zero results of + and - are exact, of * and / within
 * 2^-1075: the extra 2^-1073 covers them (and is absorbed by any normal r). An infinite r
 * gives NaN, which the evaluator treats as failure. */
static inline double dn(double x) { return (x - fabs(x) * 0x1p-52) - 0x1p-1073; }
static inline double upw(double x) { return (x + fabs(x) * 0x1p-52) + 0x1p-1073; }
static inline int bad_iv(iv a) { return !(isfinite(a.lo) && isfinite(a.hi)); }
static inline iv mk(double lo, double hi) { iv r = {lo, hi}; return r; }
static inline iv point(double x) { return mk(x, x); }
static inline iv nan_iv(void) { return mk(NAN, NAN); }
static inline iv zero(void) { return mk(0.0, 0.0); }

static inline iv add(iv a, iv b) { return mk(dn(a.lo + b.lo), upw(a.hi + b.hi)); }
static inline iv sub(iv a, iv b) { return mk(dn(a.lo - b.hi), upw(a.hi - b.lo)); }
static inline iv neg(iv a) { return mk(-a.hi, -a.lo); }
static inline iv twice(iv a) { return mk(2.0 * a.lo, 2.0 * a.hi); }   /* exact (or inf) */

static inline iv mul(iv a, iv b) {
    if (a.lo == 0.0 && a.hi == 0.0) return zero();
    if (b.lo == 0.0 && b.hi == 0.0) return zero();
    double p1 = a.lo * b.lo, p2 = a.lo * b.hi, p3 = a.hi * b.lo, p4 = a.hi * b.hi;
    double lo = fmin(fmin(p1, p2), fmin(p3, p4)), hi = fmax(fmax(p1, p2), fmax(p3, p4));
    if (isnan(p1) || isnan(p2) || isnan(p3) || isnan(p4)) return nan_iv();
    return mk(dn(lo), upw(hi));
}

static inline iv sq(iv a) {
    double l = fabs(a.lo), h = fabs(a.hi);
    double mn = (a.lo <= 0.0 && a.hi >= 0.0) ? 0.0 : fmin(l, h), mx = fmax(l, h);
    double lo = mn * mn;
    if (mx == 0.0) return zero();
    return mk(lo > 0.0 ? dn(lo) : 0.0, upw(mx * mx));
}

static inline iv divi(iv a, iv b) {
    if (!(b.lo > 0.0 || b.hi < 0.0)) return nan_iv();
    if (a.lo == 0.0 && a.hi == 0.0) return zero();
    double p1 = a.lo / b.lo, p2 = a.lo / b.hi, p3 = a.hi / b.lo, p4 = a.hi / b.hi;
    if (isnan(p1) || isnan(p2) || isnan(p3) || isnan(p4)) return nan_iv();
    double lo = fmin(fmin(p1, p2), fmin(p3, p4)), hi = fmax(fmax(p1, p2), fmax(p3, p4));
    return mk(dn(lo), upw(hi));
}

static inline iv scale(iv a, double s) { return mul(a, point(s)); }
static inline iv hull(iv a, iv b) { return mk(fmin(a.lo, b.lo), fmax(a.hi, b.hi)); }

static inline iv iexp(iv a) {
    double l = exp(a.lo), h = exp(a.hi);
    double lo = dn(dn(l - SUBNORMAL) * (1.0 - ENC_LIBM_REL));
    double hi = upw(upw(h + SUBNORMAL) * (1.0 + 2.0 * ENC_LIBM_REL));
    if (!(lo > 0.0)) lo = 0.0;
    if (isnan(a.lo) || isnan(a.hi)) return nan_iv();
    return mk(lo, hi);
}

static inline iv isqrt(iv a) {
    if (isnan(a.lo) || isnan(a.hi) || a.hi < 0.0) return nan_iv();
    double lo = a.lo > 0.0 ? dn(sqrt(a.lo)) : 0.0;
    if (lo < 0.0) lo = 0.0;
    return mk(lo, upw(sqrt(a.hi)));
}

/* sin (shift = 0) or cos (shift = 1) over [a.lo, a.hi]: the endpoints' values widened by
 * ENC_LIBM_ABS, and +-1 wherever an extremum x = pi/2 + j pi (sin) or j pi (cos) may lie in
 * the interval (tested with a slack far larger than the error of the float pi times j). */
static iv trig(iv a, int shift) {
    if (isnan(a.lo) || isnan(a.hi)) return nan_iv();
    if (!(fabs(a.lo) < ENC_LIBM_MAX_ARG && fabs(a.hi) < ENC_LIBM_MAX_ARG) ||
        a.hi - a.lo > 7.0) return mk(-1.0, 1.0);
    double fl = shift ? cos(a.lo) : sin(a.lo), fh = shift ? cos(a.hi) : sin(a.hi);
    double lo = fmin(fl, fh), hi = fmax(fl, fh);
    lo = dn(lo - ENC_LIBM_ABS);
    hi = upw(hi + ENC_LIBM_ABS);
    const double pi = 3.141592653589793, slack = 1e-9;
    double offset = shift ? 0.0 : pi / 2.0;
    double j0 = floor((a.lo - offset) / pi) - 1.0, j1 = ceil((a.hi - offset) / pi) + 1.0;
    for (double j = j0; j <= j1; j += 1.0) {
        double x = offset + j * pi;
        if (x >= a.lo - slack && x <= a.hi + slack) {
            long parity = (long)fmod(fabs(j), 2.0);
            if (parity == 0) hi = 1.0; else lo = -1.0;
        }
    }
    if (lo < -1.0) lo = -1.0;
    if (hi > 1.0) hi = 1.0;
    return mk(lo, hi);
}

/* ---------------------------------------------------------------- the evaluator state */
typedef struct {
    int K, n, grad;
    iv *V;        /* value coefficients, [m][K + 1] */
    iv *A;        /* auxiliary series (cos of a sin, sin of a cos), [m][K + 1] */
    iv *G;        /* gradients, [m][K + 1][n] */
    iv *GA;       /* gradients of the auxiliary series */
    int *origin;  /* first instruction that made the value non-finite, [m][K + 1] */
} enc_state;

#define VAL(s, i, k) ((s)->V[(size_t)(i) * ((s)->K + 1) + (k)])
#define AUX(s, i, k) ((s)->A[(size_t)(i) * ((s)->K + 1) + (k)])
#define GRD(s, i, k) (&(s)->G[((size_t)(i) * ((s)->K + 1) + (k)) * (s)->n])
#define GAX(s, i, k) (&(s)->GA[((size_t)(i) * ((s)->K + 1) + (k)) * (s)->n])
#define ORG(s, i, k) ((s)->origin[(size_t)(i) * ((s)->K + 1) + (k)])

static void set_grad(iv *g, int n, iv v) { for (int d = 0; d < n; d++) g[d] = v; }

/* sum_{j=j0}^{j1} w_j a_j b_{k-j} with weight w_j = j (weighted) or 1 */
static iv conv(const enc_state *s, int ia, int ib, int useaux_b, int j0, int j1, int k,
               int weighted) {
    iv acc = zero();
    for (int j = j0; j <= j1; j++) {
        iv bj = useaux_b ? AUX(s, ib, k - j) : VAL(s, ib, k - j);
        iv term = mul(VAL(s, ia, j), bj);
        if (weighted) term = scale(term, (double)j);
        acc = add(acc, term);
    }
    return acc;
}

/* gradient of sum_{j=j0}^{j1} w_j a_j b_{k-j}: sum w_j (da_j b_{k-j} + a_j db_{k-j}), added to out */
static void conv_grad(const enc_state *s, iv *out, int ia, int da, int ib, int db, int useaux_b,
                      int j0, int j1, int k, int weighted) {
    int n = s->n;
    for (int j = j0; j <= j1; j++) {
        iv aj = VAL(s, ia, j);
        iv bj = useaux_b ? AUX(s, ib, k - j) : VAL(s, ib, k - j);
        const iv *gaj = GRD(s, ia, j);
        const iv *gbj = useaux_b ? GAX(s, ib, k - j) : GRD(s, ib, k - j);
        double w = weighted ? (double)j : 1.0;
        for (int d = 0; d < n; d++) {
            iv term = zero();
            if (da) term = mul(gaj[d], bj);
            if (db) term = add(term, mul(aj, gbj[d]));
            if (weighted) term = scale(term, w);
            out[d] = add(out[d], term);
        }
    }
}

static int origin_of(const enc_state *s, int a, int b, int k, int self) {
    if (a >= 0 && bad_iv(VAL(s, a, k))) return ORG(s, a, k);
    if (b >= 0 && bad_iv(VAL(s, b, k))) return ORG(s, b, k);
    return self;
}

/*
 * Evaluate the program at coefficient k for every instruction.
 * op, a1, a2, cst, xin: the program (xin: state index of ENC_X); dep[i]: the instruction
 * depends on the state (else its gradient is zero and not stored).
 */
static void eval_order(enc_state *s, int m, const int *op, const int *a1, const int *a2,
                       const double *cst, const int *xin, const unsigned char *dep, int k,
                       iv t, const iv *xk, const iv *gxk) {
    int n = s->n, grad = s->grad;   /* n: gradient directions */
    for (int i = 0; i < m; i++) {
        int a = a1[i], b = a2[i];
        iv r = zero();
        iv *g = grad ? GRD(s, i, k) : NULL;
        int gi = grad && dep[i];
        int da = gi && a >= 0 && dep[a], db = gi && b >= 0 && dep[b];
        if (g) set_grad(g, n, zero());
        switch (op[i]) {
        case ENC_CONST: r = k == 0 ? point(cst[i]) : zero(); break;
        case ENC_T: r = k == 0 ? t : (k == 1 ? point(1.0) : zero()); break;
        case ENC_X:
            r = xk[xin[i]];
            if (gi) for (int d = 0; d < n; d++) g[d] = gxk[(size_t)xin[i] * n + d];
            break;
        case ENC_ADD: case ENC_SUB: {
            iv va = VAL(s, a, k), vb = VAL(s, b, k);
            r = op[i] == ENC_ADD ? add(va, vb) : sub(va, vb);
            if (gi) {
                const iv *ga = GRD(s, a, k), *gb = GRD(s, b, k);
                for (int d = 0; d < n; d++) {
                    iv x = da ? ga[d] : zero(), y = db ? gb[d] : zero();
                    g[d] = op[i] == ENC_ADD ? add(x, y) : sub(x, y);
                }
            }
            break;
        }
        case ENC_NEG: case ENC_TWICE: {
            iv va = VAL(s, a, k);
            r = op[i] == ENC_NEG ? neg(va) : twice(va);
            if (gi) {
                const iv *ga = GRD(s, a, k);
                for (int d = 0; d < n; d++) g[d] = op[i] == ENC_NEG ? neg(ga[d]) : twice(ga[d]);
            }
            break;
        }
        case ENC_MUL: case ENC_SQ: {
            int bb = op[i] == ENC_SQ ? a : b;
            int dbb = op[i] == ENC_SQ ? da : db;
            if (op[i] == ENC_SQ && k == 0) r = sq(VAL(s, a, 0));
            else r = conv(s, a, bb, 0, 0, k, k, 0);
            if (gi) conv_grad(s, g, a, da, bb, dbb, 0, 0, k, k, 0);
            break;
        }
        case ENC_DIV: case ENC_INV: {
            /* c = a / b (INV: a = 1, b = arg): b_0 c_k = a_k - sum_{j=1}^k b_j c_{k-j} */
            int bi = op[i] == ENC_INV ? a : b;
            iv b0 = VAL(s, bi, 0);
            iv ak = op[i] == ENC_INV ? (k == 0 ? point(1.0) : zero()) : VAL(s, a, k);
            iv num = sub(ak, k >= 1 ? conv(s, bi, i, 0, 1, k, k, 0) : zero());
            r = divi(num, b0);
            if (gi) {
                int dbi = dep[bi];
                int dai = op[i] == ENC_INV ? 0 : da;
                /* grad: (da_k - sum_{j=0}^k db_j c_{k-j} - sum_{j=1}^k b_j dc_{k-j}) / b_0 */
                iv *tmp = g;
                if (dai) { const iv *ga = GRD(s, a, k); for (int d = 0; d < n; d++) tmp[d] = ga[d]; }
                for (int j = 0; j <= k; j++) {
                    iv cj = j == 0 ? r : VAL(s, i, k - j);  /* c_{k-j}: r when j == 0 */
                    const iv *gbj = GRD(s, bi, j);
                    const iv *gcj = j >= 1 ? GRD(s, i, k - j) : NULL;
                    iv bj = VAL(s, bi, j);
                    for (int d = 0; d < n; d++) {
                        if (dbi) tmp[d] = sub(tmp[d], mul(gbj[d], cj));
                        if (j >= 1) tmp[d] = sub(tmp[d], mul(bj, gcj[d]));
                    }
                }
                for (int d = 0; d < n; d++) g[d] = divi(tmp[d], b0);
            }
            break;
        }
        case ENC_EXP: {
            if (k == 0) r = iexp(VAL(s, a, 0));
            else r = divi(conv(s, a, i, 0, 1, k, k, 1), point((double)k));
            if (gi) {
                if (k == 0) {
                    const iv *ga = GRD(s, a, 0);
                    for (int d = 0; d < n; d++) g[d] = mul(r, ga[d]);
                } else {
                    conv_grad(s, g, a, da, i, 1, 0, 1, k, k, 1);
                    for (int d = 0; d < n; d++) g[d] = divi(g[d], point((double)k));
                }
            }
            break;
        }
        case ENC_SIN: case ENC_COS: {
            /* s' = c a', c' = -s a'. V holds the instruction's own function, A the other. */
            int is_sin = op[i] == ENC_SIN;
            iv own, other;
            if (k == 0) {
                iv va = VAL(s, a, 0);
                own = trig(va, is_sin ? 0 : 1);
                other = trig(va, is_sin ? 1 : 0);
            } else {
                iv cs = conv(s, a, i, 1, 1, k, k, 1);    /* sum j a_j other_{k-j} */
                iv co = conv(s, a, i, 0, 1, k, k, 1);    /* sum j a_j own_{k-j} */
                own = divi(cs, point(is_sin ? (double)k : -(double)k));
                other = divi(co, point(is_sin ? -(double)k : (double)k));
            }
            r = own;
            AUX(s, i, k) = other;
            if (gi) {
                iv *go = GAX(s, i, k);
                set_grad(go, n, zero());
                if (k == 0) {
                    const iv *ga = GRD(s, a, 0);
                    for (int d = 0; d < n; d++) {
                        g[d] = is_sin ? mul(other, ga[d]) : neg(mul(other, ga[d]));
                        go[d] = is_sin ? neg(mul(own, ga[d])) : mul(own, ga[d]);
                    }
                } else {
                    conv_grad(s, g, a, da, i, 1, 1, 1, k, k, 1);
                    conv_grad(s, go, a, da, i, 1, 0, 1, k, k, 1);
                    double ks = is_sin ? (double)k : -(double)k;
                    for (int d = 0; d < n; d++) {
                        g[d] = divi(g[d], point(ks));
                        go[d] = divi(go[d], point(-ks));
                    }
                }
            } else if (grad) {
                set_grad(GAX(s, i, k), n, zero());
            }
            break;
        }
        case ENC_TANH: {
            /* c = tanh(a): c' = (1 - c^2) a'; not produced by the default loop */
            r = nan_iv();
            if (gi) set_grad(g, n, nan_iv());
            break;
        }
        case ENC_SQRT: {
            iv a0 = VAL(s, a, 0);
            int smooth = a0.lo > 0.0;
            if (k == 0) r = isqrt(a0);
            else if (!smooth) r = nan_iv();
            else {
                iv c0 = VAL(s, i, 0);
                iv acc = VAL(s, a, k);
                for (int j = 1; j <= k - 1; j++) acc = sub(acc, mul(VAL(s, i, j), VAL(s, i, k - j)));
                r = divi(acc, twice(c0));
            }
            if (gi) {
                if (!smooth) set_grad(g, n, nan_iv());
                else {
                    iv c0 = k == 0 ? r : VAL(s, i, 0);
                    const iv *ga = GRD(s, a, k);
                    for (int d = 0; d < n; d++) g[d] = da ? ga[d] : zero();
                    if (k >= 1) {
                        const iv *gc0 = GRD(s, i, 0);
                        for (int d = 0; d < n; d++) g[d] = sub(g[d], twice(mul(r, gc0[d])));
                        for (int j = 1; j <= k - 1; j++) {
                            const iv *gcj = GRD(s, i, j), *gck = GRD(s, i, k - j);
                            iv cj = VAL(s, i, j), ck = VAL(s, i, k - j);
                            for (int d = 0; d < n; d++)
                                g[d] = sub(g[d], add(mul(gcj[d], ck), mul(cj, gck[d])));
                        }
                    }
                    for (int d = 0; d < n; d++) g[d] = divi(g[d], twice(c0));
                }
            }
            break;
        }
        case ENC_FABS: {
            iv a0 = VAL(s, a, 0), ak = VAL(s, a, k);
            if (a0.lo > 0.0) r = ak;
            else if (a0.hi < 0.0) r = neg(ak);
            else if (k == 0 && !bad_iv(a0))
                r = mk(0.0, fmax(fabs(a0.lo), fabs(a0.hi)));
            else r = nan_iv();
            if (gi) {
                const iv *ga = GRD(s, a, k);
                for (int d = 0; d < n; d++)
                    g[d] = a0.lo > 0.0 ? (da ? ga[d] : zero()) :
                           a0.hi < 0.0 ? (da ? neg(ga[d]) : zero()) : nan_iv();
            }
            break;
        }
        case ENC_LT: case ENC_LE: {
            if (k == 0) {
                iv va = VAL(s, a, 0), vb = VAL(s, b, 0);
                if (bad_iv(va) || bad_iv(vb)) r = nan_iv();
                else if (op[i] == ENC_LT)
                    r = va.hi < vb.lo ? point(1.0) : (va.lo >= vb.hi ? zero() : mk(0.0, 1.0));
                else
                    r = va.hi <= vb.lo ? point(1.0) : (va.lo > vb.hi ? zero() : mk(0.0, 1.0));
            } else r = zero();
            break;
        }
        case ENC_NOT: {
            iv va = VAL(s, a, 0);
            if (k == 0) r = bad_iv(va) ? nan_iv() : mk(va.hi == 0.0 ? 1.0 : 0.0,
                                                       va.lo == 0.0 ? 1.0 : 0.0);
            else r = zero();
            break;
        }
        case ENC_IF_ELSE_ZERO: {
            iv c0 = VAL(s, a, 0);
            int taken = !bad_iv(c0) && c0.lo > 0.0;           /* c != 0 on the whole box */
            int skipped = !bad_iv(c0) && c0.lo == 0.0 && c0.hi == 0.0;
            if (taken) {
                r = VAL(s, b, k);
                if (gi) {
                    const iv *gb = GRD(s, b, k);
                    for (int d = 0; d < n; d++) g[d] = db ? gb[d] : zero();
                }
            } else if (skipped) {
                r = zero();
            } else {
                r = (k == 0 && !bad_iv(VAL(s, b, 0))) ? hull(zero(), VAL(s, b, 0)) : nan_iv();
                if (gi) set_grad(g, n, nan_iv());
            }
            break;
        }
        default:
            r = nan_iv();
        }
        VAL(s, i, k) = r;
        int badv = bad_iv(r);
        if (gi && !badv) for (int d = 0; d < n; d++) if (bad_iv(g[d])) { badv = 1; break; }
        if (badv) {
            int self = i;
            if (op[i] == ENC_IF_ELSE_ZERO) self = origin_of(s, b, -1, k, i);
            else if (op[i] != ENC_FABS && op[i] != ENC_SQRT && op[i] != ENC_DIV &&
                     op[i] != ENC_INV) self = origin_of(s, a, b, k, i);
            else {
                int o = origin_of(s, a, op[i] == ENC_DIV ? b : -1, k, -1);
                self = o >= 0 ? o : i;
            }
            ORG(s, i, k) = self;
            if (!bad_iv(r)) VAL(s, i, k) = nan_iv();   /* a bad gradient spoils the value */
        } else {
            ORG(s, i, k) = -1;
        }
    }
}

/*
 * The Taylor coefficients of the flow through the box X at the time interval t.
 *
 * m, op, a1, a2, cst, xin, dep: the program; out[0..n-1]: the instruction of each component
 * of f, out[n..n+ny-1]: those of g.
 * K: highest order; t_lo, t_hi: the time; x_lo, x_hi (n): the box.
 * grad: > 0: also the gradients with respect to x(t0) of the orders 0 .. grad - 1;
 * d0, d1: the directions computed (x(t0) components d0 .. d1 - 1).
 * xc (out, (K+1) x n x 2): x_[k] as [lo, hi]; gc (out, (K+1) x ny x 2): g_[k];
 * xg (out, (K+1) x n x (d1 - d0) x 2, only with grad): d x_[k] / d x(t0) [k][i][j]
 * (zero for the orders without gradients).
 * bad (out): the instruction whose non-smoothness (or overflow) spoiled an output, else -1;
 * bad_order (out): its order.
 * Returns 0 when every output coefficient is finite, 1 otherwise, -1 when out of memory.
 */
int enc_taylor(int m, const int *op, const int *a1, const int *a2, const double *cst,
               const int *xin, const unsigned char *dep, int n, int ny, const int *out,
               int K, double t_lo, double t_hi, const double *x_lo, const double *x_hi,
               int grad, int d0, int d1, double *xc, double *gc, double *xg, int *bad,
               int *bad_order) {
    enc_state s;
    int nd = grad ? d1 - d0 : 0;
    int gmax = grad > 0 ? grad - 1 : -1;     /* gradients of orders 0 .. grad - 1 */
    s.K = K; s.n = nd; s.grad = grad > 0;
    size_t cells = (size_t)m * (K + 1);
    s.V = malloc(cells * sizeof(iv));
    s.A = malloc(cells * sizeof(iv));
    s.origin = malloc(cells * sizeof(int));
    s.G = grad ? malloc(cells * nd * sizeof(iv)) : NULL;
    s.GA = grad ? malloc(cells * nd * sizeof(iv)) : NULL;
    iv *xk = malloc((size_t)(K + 2) * n * sizeof(iv));
    iv *gxk = grad ? malloc((size_t)(K + 2) * n * nd * sizeof(iv)) : NULL;
    int status = 0;
    if (!s.V || !s.A || !s.origin || !xk || (grad && (!s.G || !s.GA || !gxk))) {
        status = -1;
        goto done;
    }
    if (grad) {
        for (size_t c = 0; c < cells * nd; c++) { s.G[c] = zero(); s.GA[c] = zero(); }
    }
    iv t = mk(t_lo, t_hi);
    for (int j = 0; j < n; j++) xk[j] = mk(x_lo[j], x_hi[j]);
    if (grad) for (int j = 0; j < n; j++) for (int d = 0; d < nd; d++)
        gxk[(size_t)j * nd + d] = point(j == d + d0 ? 1.0 : 0.0);
    *bad = -1;
    *bad_order = -1;
    for (int k = 0; k <= K; k++) {
        s.grad = k <= gmax;
        eval_order(&s, m, op, a1, a2, cst, xin, dep, k, t, xk + (size_t)k * n,
                   s.grad ? gxk + (size_t)k * n * nd : NULL);
        for (int j = 0; j < n; j++) {
            iv v = xk[(size_t)k * n + j];
            xc[((size_t)k * n + j) * 2] = v.lo;
            xc[((size_t)k * n + j) * 2 + 1] = v.hi;
            if (grad) for (int d = 0; d < nd; d++) {
                iv gv = k <= gmax ? gxk[((size_t)k * n + j) * nd + d] : zero();
                xg[(((size_t)k * n + j) * nd + d) * 2] = gv.lo;
                xg[(((size_t)k * n + j) * nd + d) * 2 + 1] = gv.hi;
            }
        }
        for (int o = 0; o < ny; o++) {
            iv v = VAL(&s, out[n + o], k);
            gc[((size_t)k * ny + o) * 2] = v.lo;
            gc[((size_t)k * ny + o) * 2 + 1] = v.hi;
            if (bad_iv(v) && *bad < 0) { *bad = ORG(&s, out[n + o], k); *bad_order = k; status = 1; }
        }
        if (k < K) {
            for (int j = 0; j < n; j++) {
                iv fk = VAL(&s, out[j], k);
                iv v = divi(fk, point((double)(k + 1)));
                if (bad_iv(v) && *bad < 0) { *bad = ORG(&s, out[j], k); *bad_order = k; status = 1; }
                xk[(size_t)(k + 1) * n + j] = v;
                if (grad && k + 1 <= gmax) {
                    const iv *gf = GRD(&s, out[j], k);
                    for (int d = 0; d < nd; d++) {
                        iv gv = dep[out[j]] ? divi(gf[d], point((double)(k + 1))) : zero();
                        if (bad_iv(gv) && *bad < 0) {
                            *bad = ORG(&s, out[j], k); *bad_order = k; status = 1;
                        }
                        gxk[((size_t)(k + 1) * n + j) * nd + d] = gv;
                    }
                }
            }
        }
    }
done:
    free(s.V); free(s.A); free(s.origin); free(s.G); free(s.GA); free(xk); free(gxk);
    return status;
}

/* libm's exp, sin, cos over an array, for the accuracy check of the Python side */
void enc_libm(int which, int count, const double *x, double *y) {
    for (int i = 0; i < count; i++)
        y[i] = which == 0 ? exp(x[i]) : (which == 1 ? sin(x[i]) : cos(x[i]));
}
