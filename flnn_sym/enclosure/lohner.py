"""The interval Taylor method with Lohner's QR wrapping control, for a :class:`~.program.Program`.

One step from t (exact) to t + h (h a multiple of :data:`TIME_QUANTUM`, so every time is an
exact float) for every start x₀ in the Lohner set x = c + B r (c a float vector, B a float
matrix with an enclosed inverse, r an interval vector):

1. **Taylor coefficients** x_[k] = x⁽ᵏ⁾/k! of the flow, by interval Taylor-mode automatic
   differentiation of the CasADi instruction list (:mod:`.native`), over the box X = hull(c + B r)
   with the gradients ∂x_[k]/∂x₀, and at the thin centre c.
2. **A priori enclosure** (high-order Picard test): with P = Σ_{k<K} [0, h]ᵏ x_[k](X), a box A
   with P + [0, h]ᴷ x_[K](A) ⊂ int A (strictly, every component) proves that every solution
   from X stays in A on [t, t + h]: at a first exit time τ Taylor's theorem with the Lagrange
   remainder (componentwise) puts x(τ) in the left side, in the interior of A, a
   contradiction. The left side Q is then itself an enclosure of the step, and x_[K](Q) the
   remainder's coefficient. This needs the right-hand side smooth on A; the evaluator says
   where it is not (:class:`~.native.TaylorCoefficients`).
3. **Mean-value form**: x(t + h) ∈ T_J(c) + Σ_{J≤k<K} hᵏ x_[k](X) + hᴷ x_[K](Q) + DT_J(X)·(x₀ − c),
   T_J(x) = Σ_{k<J} hᵏ x_[k](x), DT_J(X) = Σ_{k<J} hᵏ ∂x_[k](X) (J = K: the classical form;
   J < K saves the costly high-order gradients).
4. **QR coordinate change** (Lohner): with M = DT(X)·B, the new centre c' = mid(T(c) + R) +
   mid(M)·mid(r), the new basis B' = Q of the QR factorisation of mid(M) with its columns
   ordered by ‖column‖·rad(r) (largest first), and r' = [B'⁻¹](T(c) + R − c') + ([B'⁻¹] M) r,
   [B'⁻¹] the enclosure of the inverse of the float Q (:func:`inverse_enclosure`).

Where the right-hand side is not smooth on the step (|q_i| at 0, a norm at 0, an undecided
branch), the step is a **first-order step**: X + [0, h]·f(A) ⊂ int A proves the enclosure A
(only continuity of f is used), and x(t + h) ∈ x₀ + h·f(A), kept in the same basis B.

Interval vectors are :class:`flnn_sym.proof.intervals.Interval`; interval matrix products are
midpoint–radius products (:func:`imatmul`) whose rounding is bounded by γₙ|A||B| and
:func:`flnn_sym.proof.intervals.up`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from .native import TaylorCoefficients, TaylorEvaluator
from .sources import TINY, Interval, up

__all__ = ["TIME_QUANTUM", "LohnerSet", "StepRecord", "StepFailure", "imatmul", "mid_rad",
           "inverse_enclosure", "lohner_step", "euler_step", "output_ranges", "hull_box",
           "power_interval", "ProgramStepper"]

TIME_QUANTUM = 2.0**-30
"""Every step is a whole number of this (so t and t + h are exact floats up to 2²³ s). [s]"""

_U = 2.0**-53


def mid_rad(iv: Interval) -> tuple[np.ndarray, np.ndarray]:
    """Midpoint and an upper bound of the radius of an interval array.

    Parameters
    ----------
    iv : Interval
        The intervals.

    Returns
    -------
    (ndarray, ndarray)
        m (floats) and r ≥ 0 with [lo, hi] ⊆ [m − r, m + r].

    Notes
    -----
    r is rounded up (one ``nextafter`` on each of hi − m and m − lo).
    """
    lo, hi = np.asarray(iv.lo, float), np.asarray(iv.hi, float)
    m = 0.5 * lo + 0.5 * hi
    r = np.maximum(np.nextafter(hi - m, np.inf), np.nextafter(m - lo, np.inf))
    return m, np.maximum(r, 0.0)


def _from_mid_rad(m: np.ndarray, r: np.ndarray) -> Interval:
    return Interval.point(m) + Interval(-np.asarray(r, float), np.asarray(r, float))


def imatmul(am: np.ndarray, ar: np.ndarray | float, bm: np.ndarray,
            br: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Midpoint–radius product of interval matrices (or a matrix and a vector).

    Parameters
    ----------
    am, ar : ndarray
        Midpoint and radius of the left factor (ar may be 0).
    bm, br : ndarray
        Midpoint and radius of the right factor (br may be 0).

    Returns
    -------
    (ndarray, ndarray)
        cm = fl(am·bm) and cr with every product of members inside [cm − cr, cm + cr].

    Notes
    -----
    |AB − am bm| ≤ |am| br + ar(|bm| + br) for A ∈ am ± ar, B ∈ bm ± br; the rounding of
    fl(am bm) is at most γₙ|am||bm| (γₙ = nu/(1 − nu), any order of summation, with or without
    FMA) plus n underflows; the radius expression is rounded up by :func:`up`.
    """
    am, bm = np.asarray(am, float), np.asarray(bm, float)
    ar = np.broadcast_to(np.asarray(ar, float), am.shape)
    br = np.broadcast_to(np.asarray(br, float), bm.shape)
    n = am.shape[-1]
    gamma = (n + 2) * _U * 1.0001
    cm = am @ bm
    abs_a, abs_b = np.abs(am), np.abs(bm)
    cr = up(abs_a @ br + ar @ (abs_b + br) + gamma * (abs_a @ abs_b) + n * TINY)
    return cm, cr


def inverse_enclosure(q: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """An enclosure of the inverse of a float matrix near an orthogonal one.

    Parameters
    ----------
    q : (n, n) ndarray
        The matrix (a computed Q of a QR factorisation).

    Returns
    -------
    (ndarray, ndarray) or None
        Midpoint qᵀ and radius of an interval matrix holding q⁻¹; None when ‖I − qᵀq‖∞ is not
        provably below 1/2.

    Notes
    -----
    With C = qᵀ and E ⊇ I − Cq (interval), ‖E‖∞ ≤ β < 1 gives q⁻¹ = (I − E)⁻¹C and
    ‖q⁻¹ − C‖∞ ≤ β‖C‖∞/(1 − β); that bound is taken entrywise.
    """
    c = q.T.copy()
    em, er = imatmul(c, 0.0, q, 0.0)
    e_abs = up(np.abs(np.eye(q.shape[0]) - em) + er)
    beta = float(np.max(up(e_abs.sum(axis=1))))
    if not beta < 0.5:
        return None
    c_norm = float(np.max(up(np.abs(c).sum(axis=1))))
    delta = float(up(beta * c_norm / (1.0 - beta) * (1.0 + 2.0**-40)))
    return c, np.full(c.shape, delta)


def weighted_sum(lo: np.ndarray, hi: np.ndarray, w_lo: np.ndarray, w_hi: np.ndarray) -> Interval:
    """An enclosure of Σ_k w_k a_k for a_k ∈ [lo_k, hi_k] and weights w_k ∈ [w_lo_k, w_hi_k] ≥ 0.

    Parameters
    ----------
    lo, hi : (K, ...) ndarray
        The terms' intervals (first axis: k).
    w_lo, w_hi : (K,) ndarray
        Non-negative weight intervals.

    Returns
    -------
    Interval
        Shape ``lo.shape[1:]``.

    Notes
    -----
    Each product's ends are the extreme of w_lo·a and w_hi·a, stepped outward by one
    ``nextafter``; the float sum of K ends is within γ_K Σ|ends| (plus underflow) of the exact
    one, which is added outward (rounded up by :func:`flnn_sym.proof.intervals.up`).
    """
    shape = (-1,) + (1,) * (lo.ndim - 1)
    wl, wh = np.asarray(w_lo, float).reshape(shape), np.asarray(w_hi, float).reshape(shape)
    with np.errstate(invalid="ignore"):
        t_lo = np.nextafter(np.minimum(wl * lo, wh * lo), -np.inf)
        t_hi = np.nextafter(np.maximum(wl * hi, wh * hi), np.inf)
    k = lo.shape[0]
    gamma = (k + 2) * _U * 1.0001
    s_lo, s_hi = t_lo.sum(axis=0), t_hi.sum(axis=0)
    e_lo = up(gamma * np.abs(t_lo).sum(axis=0) + k * TINY)
    e_hi = up(gamma * np.abs(t_hi).sum(axis=0) + k * TINY)
    out_lo = np.nextafter(s_lo - e_lo, -np.inf)
    out_hi = np.nextafter(s_hi + e_hi, np.inf)
    bad = np.isnan(out_lo) | np.isnan(out_hi)
    return Interval(np.where(bad, -np.inf, out_lo), np.where(bad, np.inf, out_hi))


def _powers(h: float, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Enclosures [lo, hi] of h⁰ … h^k (h ≥ 0)."""
    lo, hi = np.empty(k + 1), np.empty(k + 1)
    lo[0] = hi[0] = 1.0
    for i in range(1, k + 1):
        lo[i] = np.nextafter(lo[i - 1] * h, -np.inf) if h > 0 else 0.0
        hi[i] = np.nextafter(hi[i - 1] * h, np.inf)
    return np.maximum(lo, 0.0), hi


def power_interval(h: float, k: int) -> Interval:
    """An enclosure of hᵏ for a float h ≥ 0.

    Parameters
    ----------
    h : float
        The step.
    k : int
        The power, ≥ 0.

    Returns
    -------
    Interval
        Scalar interval holding hᵏ.

    Notes
    -----
    Repeated outward-rounded products.
    """
    out = Interval.point(1.0)
    for _ in range(k):
        out = out * h
    return out


def hull_box(c: np.ndarray, b: np.ndarray, r: Interval) -> Interval:
    """The interval hull of the Lohner set c + B r.

    Parameters
    ----------
    c : (n,) ndarray
        Centre.
    b : (n, n) ndarray
        Basis.
    r : Interval
        Coordinates (n,).

    Returns
    -------
    Interval
        A box holding c + B r.

    Notes
    -----
    Midpoint–radius product, then the outward-rounded sum with c.
    """
    rm, rr = mid_rad(r)
    pm, pr = imatmul(b, 0.0, rm, rr)
    return Interval.point(c) + _from_mid_rad(pm, pr)


def _require_exact(t: float, h: float) -> None:
    if not (h > 0 and Fraction(t) + Fraction(h) == Fraction(t + h)):
        raise StepFailure(f"t + h is not an exact float sum (t = {t!r}, h = {h!r})")


def _intersect(a: Interval, b: Interval) -> Interval:
    return Interval(np.maximum(a.lo, b.lo), np.minimum(a.hi, b.hi))


@dataclass
class LohnerSet:
    """The set c + B r of states at time t, and its box.

    Parameters
    ----------
    t : float
        Time (exact). [s]
    c : (n,) ndarray
        Centre.
    b : (n, n) ndarray
        Basis.
    b_inv : (ndarray, ndarray)
        Midpoint and radius of an enclosure of B⁻¹.
    r : Interval
        Coordinates.
    box : Interval
        A box holding the set.

    Notes
    -----
    :meth:`point` starts from one state, :meth:`from_box` from a box.
    """

    t: float
    c: np.ndarray
    b: np.ndarray
    b_inv: tuple[np.ndarray, np.ndarray]
    r: Interval
    box: Interval

    @classmethod
    def from_box(cls, t: float, box: Interval) -> LohnerSet:
        """The set of all states in a box.

        Parameters
        ----------
        t : float
            Time. [s]
        box : Interval
            The box (n,).

        Returns
        -------
        LohnerSet
            c = mid, B = I, r = box − c.

        Notes
        -----
        A point is a box of width 0.
        """
        c, _ = mid_rad(box)
        n = c.size
        r = box - Interval.point(c)
        eye = np.eye(n)
        return cls(t=float(t), c=c, b=eye, b_inv=(eye, np.zeros((n, n))), r=r, box=box)


@dataclass
class StepRecord:
    """What one accepted step proved.

    Parameters
    ----------
    t, h : float
        Start and length. [s]
    kind : str
        ``taylor`` or ``first-order``.
    order : int
        K (1 for a first-order step).
    start : Interval
        Box at t (the set the step started from).
    apriori : Interval
        The box A of the inclusion test.
    enclosure : Interval
        A box holding every solution on [t, t + h].
    end : Interval
        A box holding every solution at t + h.
    outputs : Interval
        Ranges of g over the step's sub-intervals, shape (pieces, ny).
    outputs_start : Interval
        g at t (ny,).
    note : str
        Why a first-order step was taken.
    remainder_width : float
        Largest width of the Taylor remainder at t + h (steers the next step).

    Notes
    -----
    Serialised into the certificate by :mod:`.certificate`.
    """

    t: float
    h: float
    kind: str
    order: int
    start: Interval
    apriori: Interval
    enclosure: Interval
    end: Interval
    outputs: Interval
    outputs_start: Interval
    note: str = ""
    remainder_width: float = 0.0


class StepFailure(Exception):
    """A step that could not be validated (the caller tries a shorter one or gives up).

    Parameters
    ----------
    reason : str
        Why.
    component : int or None
        The state component that failed, when one did.
    instruction : int or None
        The instruction that was not smooth, when that was the reason.

    Notes
    -----
    Internal to the integrator; the public result reports the last one.
    """

    def __init__(self, reason: str, component: int | None = None,
                 instruction: int | None = None) -> None:
        super().__init__(reason)
        self.reason, self.component, self.instruction = reason, component, instruction


def _polynomial_range(coeffs: Interval, last: Interval, tau: Interval) -> Interval:
    """Σ_{k<K} τᵏ a_k + τᴷ a_K for τ in an interval (Horner), coefficients (K, m)."""
    acc = last
    for k in range(coeffs.lo.shape[0] - 1, -1, -1):
        acc = Interval(coeffs.lo[k], coeffs.hi[k]) + acc * tau
    return acc


def output_ranges(g_x: np.ndarray, g_last: np.ndarray, h: float, pieces: int) -> Interval:
    """Ranges of the outputs g along the step, on ``pieces`` equal sub-intervals of [0, h].

    Parameters
    ----------
    g_x : (K, ny, 2) ndarray
        g_[k] over the start box, k < K.
    g_last : (ny, 2) ndarray
        g_[K] over the step's enclosure.
    h : float
        Step. [s]
    pieces : int
        Sub-intervals.

    Returns
    -------
    Interval
        Shape (pieces, ny).

    Notes
    -----
    g(t + τ) = Σ_{k<K} τᵏ g_[k](x₀) + τᴷ g_[K](ξ) (Lagrange, componentwise); on τ ∈ [a, b] each
    τᵏ is taken in [aᵏ, bᵏ] (:func:`weighted_sum`).
    """
    coeffs = np.concatenate([g_x, g_last[None]], axis=0)
    k = coeffs.shape[0] - 1
    lo, hi = [], []
    for i in range(pieces):
        a = max(np.nextafter(h * i / pieces, -np.inf), 0.0) if i else 0.0
        b = min(np.nextafter(h * (i + 1) / pieces, np.inf), h) if i + 1 < pieces else h
        a_lo, _ = _powers(a, k)
        _, b_hi = _powers(b, k)
        rng = weighted_sum(coeffs[..., 0], coeffs[..., 1], a_lo, b_hi)
        lo.append(rng.lo)
        hi.append(rng.hi)
    return Interval(np.array(lo), np.array(hi))


def _coeff_iv(arr: np.ndarray) -> Interval:
    return Interval(arr[..., 0], arr[..., 1])


NON_SMOOTH = ("fabs", "if_else_zero", "sqrt")
"""Operations whose failure on a box means a kink of the right-hand side (|·|, a branch, a norm
at 0); any other failure (division by an interval holding 0, overflow) means the box is too
wide, i.e. the step too long."""


def _bad(c: TaylorCoefficients, what: str, names) -> StepFailure:
    op = names[c.bad] if 0 <= c.bad < len(names) else "overflow"
    if op in NON_SMOOTH:
        return StepFailure(f"the right-hand side is not smooth on the {what} ({op} at "
                           f"instruction {c.bad}, Taylor order {c.bad_order})", instruction=c.bad)
    return StepFailure(f"the Taylor coefficients are not finite on the {what} ({op} at "
                       f"instruction {c.bad}, Taylor order {c.bad_order})")


def _check_inclusion(inner: Interval, outer: Interval) -> int | None:
    """The first component where inner is not strictly inside outer, else None."""
    ok = (inner.lo > outer.lo) & (inner.hi < outer.hi)
    bad = np.flatnonzero(~ok)
    return None if bad.size == 0 else int(bad[0])


def _inflate(box: Interval, factor: float, floor: float) -> Interval:
    m, r = mid_rad(box)
    r = r * (1.0 + factor) + floor * (1.0 + np.abs(m))
    return _from_mid_rad(m, r)


@dataclass
class ProgramStepper:
    """Validated steps of one program: Taylor with Lohner's QR, or first order.

    Parameters
    ----------
    evaluator : TaylorEvaluator
        The compiled evaluator of the program.
    order : int
        Taylor order K.
    pieces : int
        Sub-intervals of a step on which the outputs are enclosed.
    apriori_tries : int
        Inflations of the a priori box before the step is called too long.
    jacobian_order : int
        J: the orders below J enter the mean-value form (with the interval Jacobian), the
        orders J … K − 1 are enclosed over the box directly (their width, about (hλ)ᵏ times
        the box's, is negligible for k ≥ J when hλ < 1, and their gradients cost most).
    counters : dict
        Taylor steps, first-order steps, rejected attempts.

    Notes
    -----
    :func:`lohner_step` and :func:`euler_step` do the work.
    """

    evaluator: TaylorEvaluator
    order: int = 12
    pieces: int = 4
    apriori_tries: int = 4
    jacobian_order: int = 6
    counters: dict = field(default_factory=lambda: {"taylor": 0, "first-order": 0,
                                                    "rejected": 0})

    def center_coefficients(self, s: LohnerSet) -> TaylorCoefficients:
        """The Taylor coefficients at the thin centre (order K − 1).

        Parameters
        ----------
        s : LohnerSet
            The current set.

        Returns
        -------
        TaylorCoefficients
            At (t, c).

        Notes
        -----
        They also propose the step (:meth:`propose`).
        """
        return self.evaluator.coefficients(self.order - 1, (s.t, s.t), s.c, s.c)

    def propose(self, center: TaylorCoefficients, tolerance: float) -> float:
        """A step length from the decay of the centre's coefficients.

        Parameters
        ----------
        center : TaylorCoefficients
            From :meth:`center_coefficients`.
        tolerance : float
            Target size of the last terms hᵏ|x_[k]|.

        Returns
        -------
        float
            h (not yet quantised).

        Notes
        -----
        min over the two highest orders of (tolerance/max|x_[k]|)^(1/k).
        """
        mags = np.max(np.abs(center.x), axis=(1, 2))
        hs = []
        for k in (self.order - 1, self.order - 2):
            if k >= 1 and mags[k] > 0 and math.isfinite(mags[k]):
                hs.append((tolerance / mags[k]) ** (1.0 / k))
        return min(hs) if hs else 1.0


def lohner_step(stepper: ProgramStepper, s: LohnerSet, h: float, center: TaylorCoefficients,
                at_x: TaylorCoefficients | None = None, apriori: Interval | None = None,
                tail_limit: float | None = None) -> tuple[LohnerSet, StepRecord,
                                                          TaylorCoefficients]:
    """One Taylor step of length h with Lohner's QR coordinates.

    Parameters
    ----------
    stepper : ProgramStepper
        Evaluator and settings.
    s : LohnerSet
        The set at t.
    h : float
        Step (a multiple of :data:`TIME_QUANTUM`). [s]
    center : TaylorCoefficients
        Coefficients at (t, c), order K − 1.
    at_x : TaylorCoefficients or None
        Coefficients with gradients over the box at t, order K − 1 (computed when None).
    apriori : Interval or None
        A given a priori box to test (a certificate's); None searches one.
    tail_limit : float or None
        Reject the step (as too long) when the orders J … K − 1, enclosed over the box, are
        wider than this; None: no such test (a re-check needs validity only).

    Returns
    -------
    (LohnerSet, StepRecord, TaylorCoefficients)
        The set at t + h, what the step proved, and ``at_x`` (for a retry with a shorter h).

    Raises
    ------
    StepFailure
        When the right-hand side is not smooth on the boxes, or the a priori test fails.

    Notes
    -----
    See the module docstring for the method.
    """
    ev, K, names = stepper.evaluator, stepper.order, stepper.evaluator.program.names
    n = s.c.size
    _require_exact(s.t, h)
    if not center.ok:
        raise _bad(center, "centre", names)
    J = min(stepper.jacobian_order, K)
    if at_x is None:
        at_x = ev.coefficients(K - 1, (s.t, s.t), s.box.lo, s.box.hi, gradients=J)
    if not at_x.ok or not np.all(np.isfinite(at_x.dx)):
        raise _bad(at_x, "start box", names)
    t_range = (s.t, s.t + h)
    hk_lo, hk_hi = _powers(h, K)
    hk = [Interval(np.float64(a), np.float64(b)) for a, b in zip(hk_lo, hk_hi, strict=True)]
    # P = sum_{k<K} [0, h^k] x_[k](X), k = 0 the box itself
    zero_lo = np.zeros(K)
    zero_lo[0] = 1.0
    p = weighted_sum(at_x.x[:K, :, 0], at_x.x[:K, :, 1], zero_lo, hk_hi[:K])
    a = _inflate(p, 0.5, 1e-13) if apriori is None else apriori
    q = None
    for _ in range(stepper.apriori_tries if apriori is None else 1):
        at_a = ev.coefficients(K, t_range, a.lo, a.hi)
        if not at_a.ok:                       # Taylor's theorem needs f smooth on A
            raise _bad(at_a, "a priori box", names)
        last = at_a.x[K]
        cand = p + Interval(last[:, 0], last[:, 1]) * Interval(0.0, hk[K].hi)
        bad = _check_inclusion(cand, a)
        if bad is None:
            q = cand
            break
        a = _inflate(Interval(np.minimum(a.lo, cand.lo), np.maximum(a.hi, cand.hi)), 1.0, 1e-12)
    if q is None:
        raise StepFailure("a priori enclosure not validated (step too long)", component=bad)
    at_q = ev.coefficients(K, t_range, q.lo, q.hi)
    if not at_q.ok:
        raise _bad(at_q, "step enclosure", names)
    rem = Interval(at_q.x[K, :, 0], at_q.x[K, :, 1]) * hk[K]
    # T(c) + R, the orders J..K-1 over the box X (no mean-value form for them)
    y = weighted_sum(center.x[:J, :, 0], center.x[:J, :, 1], hk_lo[:J], hk_hi[:J]) + rem
    tail_width = 0.0
    if J < K:
        tail = weighted_sum(at_x.x[J:K, :, 0], at_x.x[J:K, :, 1], hk_lo[J:K], hk_hi[J:K])
        tail_width = float(np.max(tail.hi - tail.lo))
        if tail_limit is not None and not tail_width <= tail_limit:
            raise StepFailure(f"the Taylor orders {J}..{K - 1} over the box are too wide "
                              f"({tail_width:.3g}): step too long")
        y = y + tail
    # DT_J(X) = sum_{k<J} h^k dx_[k](X)
    dx = at_x.dx
    dt_iv = weighted_sum(dx[:J, ..., 0], dx[:J, ..., 1], hk_lo[:J], hk_hi[:J])
    dtm, dtr = mid_rad(dt_iv)
    mm, mr = imatmul(dtm, dtr, s.b, 0.0)
    rm, rr = mid_rad(s.r)
    ym, _ = mid_rad(y)
    c_new = ym + mm @ rm
    weights = np.linalg.norm(mm, axis=0) * np.maximum(rr, 1e-300)
    order = np.argsort(-weights, kind="stable")
    qmat, upper = np.linalg.qr(mm[:, order])
    qmat = qmat * np.where(np.diag(upper) < 0, -1.0, 1.0)
    inv = inverse_enclosure(qmat)
    if inv is None:
        qmat, inv = np.eye(n), (np.eye(n), np.zeros((n, n)))
    # r' = [Q^-1](y - c') + ([Q^-1] M) r
    dm, dr = mid_rad(y - Interval.point(c_new))
    am, ar = imatmul(inv[0], inv[1], dm, dr)
    pm, pr = imatmul(inv[0], inv[1], mm, mr)
    bm, br = imatmul(pm, pr, rm, rr)
    r_new = _from_mid_rad(am, ar) + _from_mid_rad(bm, br)
    box = hull_box(c_new, qmat, r_new)
    # the same set as y + M r, and the step's enclosure at t + h
    mrm, mrr = imatmul(mm, mr, rm, rr)
    direct = y + _from_mid_rad(mrm, mrr)
    box = _intersect(_intersect(box, direct), q)
    g_start = Interval(at_x.g[0, :, 0], at_x.g[0, :, 1])
    outs = output_ranges(at_x.g[:K], at_q.g[K], h, stepper.pieces)
    rec = StepRecord(t=s.t, h=h, kind="taylor", order=K, start=s.box, apriori=a, enclosure=q,
                     end=box, outputs=outs, outputs_start=g_start,
                     remainder_width=float(np.max(rem.hi - rem.lo)) + tail_width)
    new = LohnerSet(t=s.t + h, c=c_new, b=qmat, b_inv=inv, r=r_new, box=box)
    return new, rec, at_x


def euler_step(stepper: ProgramStepper, s: LohnerSet, h: float, note: str = "",
               apriori: Interval | None = None) -> tuple[LohnerSet, StepRecord]:
    """One first-order step: needs only continuity of the right-hand side.

    Parameters
    ----------
    stepper : ProgramStepper
        Evaluator and settings.
    s : LohnerSet
        The set at t.
    h : float
        Step. [s]
    note : str
        Why the Taylor step was not used.
    apriori : Interval or None
        A given a priori box to test (a certificate's); None searches one.

    Returns
    -------
    (LohnerSet, StepRecord)
        The set at t + h (same basis), and what the step proved.

    Raises
    ------
    StepFailure
        When the a priori test fails or f is not finite on the box.

    Notes
    -----
    X + [0, h] f([t, t + h], A) ⊂ int A proves A; x(t + h) = x₀ + ∫f ∈ x₀ + h f(A).
    """
    ev = stepper.evaluator
    _require_exact(s.t, h)
    t_range = (s.t, s.t + h)
    f0 = ev.coefficients(1, (s.t, s.t), s.box.lo, s.box.hi).x[1]
    if not np.all(np.isfinite(f0)):
        raise StepFailure("the right-hand side is not finite on the start box")
    hh = Interval(0.0, h)
    a = _inflate(s.box + Interval(f0[:, 0], f0[:, 1]) * hh, 0.5, 1e-13) if apriori is None \
        else apriori
    enc, fa, ga = None, None, None
    for _ in range(stepper.apriori_tries if apriori is None else 1):
        c = ev.coefficients(1, t_range, a.lo, a.hi)
        fa_try = c.x[1]
        if not (np.all(np.isfinite(fa_try)) and np.all(np.isfinite(c.g[0]))):
            raise StepFailure("the right-hand side is not finite on the a priori box")
        cand = s.box + Interval(fa_try[:, 0], fa_try[:, 1]) * hh
        bad = _check_inclusion(cand, a)
        if bad is None:
            enc, fa, ga = cand, fa_try, c.g[0]
            break
        a = _inflate(Interval(np.minimum(a.lo, cand.lo), np.maximum(a.hi, cand.hi)), 1.0, 1e-12)
    if enc is None:
        raise StepFailure("first-order a priori enclosure not validated", component=bad)
    f_iv = Interval(fa[:, 0], fa[:, 1])
    y = Interval.point(s.c) + f_iv * h
    c_new, _ = mid_rad(y)
    dm, dr = mid_rad(y - Interval.point(c_new))
    am, ar = imatmul(s.b_inv[0], s.b_inv[1], dm, dr)
    r_new = s.r + _from_mid_rad(am, ar)
    box = _intersect(hull_box(c_new, s.b, r_new), s.box + f_iv * h)
    box = _intersect(box, enc)
    g_range = Interval(ga[None, :, 0].repeat(stepper.pieces, 0),
                       ga[None, :, 1].repeat(stepper.pieces, 0))
    g0 = ev.coefficients(0, (s.t, s.t), s.box.lo, s.box.hi).g[0]
    rec = StepRecord(t=s.t, h=h, kind="first-order", order=1, start=s.box, apriori=a,
                     enclosure=enc, end=box, outputs=g_range,
                     outputs_start=Interval(g0[:, 0], g0[:, 1]), note=note)
    return LohnerSet(t=s.t + h, c=c_new, b=s.b, b_inv=s.b_inv, r=r_new, box=box), rec
