"""Outward-rounded interval and affine arithmetic over many boxes at once (NumPy).

Every function here returns a set that contains the exact real result for every input in
the input sets. The rounding rules, and why they hold:

- **Basic operations.** NumPy's float64 ``+ − × ÷`` and ``sqrt`` are IEEE 754 operations,
  correctly rounded to nearest, so the exact result lies within half an ulp of the computed
  one, hence between its two neighbours: one :func:`numpy.nextafter` outward per operation
  encloses it (:class:`Interval`; overflow gives ±inf, which still encloses).
- **Sums and products of non-negative floats** (error radii of affine forms): an expression
  of at most 2¹² roundings to nearest of ``+`` and ``×`` on non-negative floats is at least
  its exact value times (1 + 2⁻⁵³)^−4096 > 1 − 2⁻⁴⁰, so :func:`up`, the computed value times
  (1 + 2⁻⁴⁰) plus :data:`TINY` (the absolute error of any underflow), rounded up by one
  ``nextafter``, is an upper bound of the exact value.
- **Rounding of affine coefficients.** A coefficient computed by at most three roundings
  from exact inputs differs from the exact one by at most 2⁻⁵⁰ times the sum of the moduli
  of its terms (3u(1 + u)² < 2⁻⁵⁰, u = 2⁻⁵³), plus :data:`TINY`; that amount is added to the
  form's error term (:data:`COEFF_REL`).
- **libm.** ``np.sin``, ``np.cos`` and ``np.exp`` are not correctly rounded. glibc documents
  errors of at most 1–2 ulp and NumPy's SIMD (SVML) kernels at most 4 ulp; the enclosures
  here assume much more: an absolute error of at most :data:`LIBM_ABS` = 2⁻⁴⁵ (≈ 128 ulp
  of 1) for sin and cos, and a relative error of at most :data:`LIBM_REL` = 2⁻⁴⁵ for exp,
  for arguments of modulus below :data:`LIBM_MAX_ARG` (larger arguments get the trivial
  range [−1, 1]).

Affine forms (:class:`Affine`) are x = c + Σₖ aₖ εₖ + e·u with εₖ ∈ [−1, 1] shared by all
forms of one box (the box's coordinates) and e ≥ 0 the radius of an error term u ∈ [−1, 1]
private to the form (the "reduced" affine arithmetic AF1: every non-affine remainder and
every rounding error is lumped into e, so a form's size stays n + 2). A non-affine function
is replaced by a linear approximation α x + ζ chosen in floating point, and its remainder
δ ≥ max |f(x) − αx − ζ| over the form's range is bounded rigorously by a closed form
(Taylor with a bound on the second derivative, or convexity: Chebyshev for 1/x, the chord
for √x and |x|); when the plain range of f is narrower, it is used instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Interval",
    "Affine",
    "up",
    "down_sub",
    "TINY",
    "COEFF_REL",
    "LIBM_ABS",
    "LIBM_REL",
    "LIBM_MAX_ARG",
    "SIGMOID_D2",
]

TINY = 2.0**-1000
"""Absolute allowance for underflow (any underflow loses less than 2⁻¹⁰⁷⁴)."""

COEFF_REL = 2.0**-50
"""Relative rounding allowance of an affine coefficient computed by at most 3 roundings."""

LIBM_ABS = 2.0**-45
"""Assumed bound on the absolute error of ``np.sin`` and ``np.cos`` (≈ 128 ulp of 1)."""

LIBM_REL = 2.0**-45
"""Assumed bound on the relative error of ``np.exp``."""

LIBM_MAX_ARG = 2.0**20
"""Arguments of larger modulus get the trivial enclosure [−1, 1] for sin and cos."""

SIGMOID_D2 = 0.0963
"""An upper bound on |σ''| (the maximum is 1/(6√3) = 0.096225…)."""

_UP_FACTOR = 1.0 + 2.0**-40
_INF = math.inf


def up(x):
    """Round an expression of non-negative floats up to a rigorous upper bound.

    Parameters
    ----------
    x : ndarray or float
        The computed value (round to nearest) of an expression of at most 2¹² ``+`` and
        ``×`` of non-negative floats.

    Returns
    -------
    ndarray or float
        A float ≥ the exact value of that expression.

    Notes
    -----
    (1 + 2⁻⁴⁰) covers the relative error of 2¹² roundings; :data:`TINY` covers underflow;
    the final ``nextafter`` covers the rounding of this product.
    """
    x = np.nextafter(x * _UP_FACTOR + TINY, _INF)
    return np.where(np.isnan(x), _INF, x)          # 0 · inf: nothing is known


def down_sub(x, y):
    """A lower bound of the exact x − y for floats x, y.

    Parameters
    ----------
    x, y : ndarray or float
        Floats (exact values).

    Returns
    -------
    ndarray or float
        nextafter(x − y, −inf) ≤ x − y.

    Notes
    -----
    One correctly rounded subtraction, then one step down.
    """
    return np.nextafter(np.subtract(x, y), -_INF)


def _lo(x):
    return np.nextafter(x, -_INF)


def _hi(x):
    return np.nextafter(x, _INF)


# --------------------------------------------------------------------------- intervals
@dataclass(frozen=True)
class Interval:
    """Closed intervals [lo, hi], one per box, with outward-rounded operations.

    Parameters
    ----------
    lo, hi : ndarray
        Lower and upper ends (same shape; lo ≤ hi).

    Notes
    -----
    Operands may be :class:`Interval` or floats (a float is taken as the exact value it
    stores; a constant that is not a float, such as π, must be passed as an enclosing
    interval, :meth:`constant`).
    """

    lo: np.ndarray
    hi: np.ndarray

    @classmethod
    def point(cls, x) -> Interval:
        """The degenerate interval [x, x].

        Parameters
        ----------
        x : array_like
            Floats.

        Returns
        -------
        Interval
            [x, x].

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        x = np.asarray(x, dtype=float)
        return cls(x, x)

    @classmethod
    def constant(cls, value: float, shape=()) -> Interval:
        """An interval enclosing a real constant given as a Python number or SymPy number.

        Parameters
        ----------
        value : float or sympy.Number
            The constant (its float is within half an ulp).
        shape : tuple
            Shape of the result.

        Returns
        -------
        Interval
            [nextafter(v, −inf), nextafter(v, inf)] with v = float(value).

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        v = float(value)
        return cls(np.full(shape, _lo(v)), np.full(shape, _hi(v)))

    @staticmethod
    def _as(other) -> Interval:
        if isinstance(other, Interval):
            return other
        return Interval.point(other)

    def __add__(self, other) -> Interval:
        o = Interval._as(other)
        return Interval(_lo(self.lo + o.lo), _hi(self.hi + o.hi))

    __radd__ = __add__

    def __neg__(self) -> Interval:
        return Interval(-self.hi, -self.lo)

    def __sub__(self, other) -> Interval:
        o = Interval._as(other)
        return Interval(_lo(self.lo - o.hi), _hi(self.hi - o.lo))

    def __rsub__(self, other) -> Interval:
        return Interval._as(other) - self

    def __mul__(self, other) -> Interval:
        o = Interval._as(other)
        with np.errstate(invalid="ignore"):
            p = np.stack([self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi])
        nan = np.any(np.isnan(p), axis=0)          # 0 · inf: nothing is known
        lo = np.where(nan, -_INF, _lo(np.nanmin(np.where(np.isnan(p), 0.0, p), axis=0)))
        hi = np.where(nan, _INF, _hi(np.nanmax(np.where(np.isnan(p), 0.0, p), axis=0)))
        return Interval(lo, hi)

    __rmul__ = __mul__

    def __truediv__(self, other) -> Interval:
        o = Interval._as(other)
        return self * o.reciprocal()

    def __rtruediv__(self, other) -> Interval:
        return Interval._as(other) * self.reciprocal()

    def reciprocal(self) -> Interval:
        """1/x; (−inf, inf) where the interval contains 0.

        Returns
        -------
        Interval
            Outward-rounded 1/hi, 1/lo.

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        zero = (self.lo <= 0) & (self.hi >= 0)
        with np.errstate(divide="ignore"):
            lo = np.where(zero, -_INF, _lo(1.0 / np.where(zero, 1.0, self.hi)))
            hi = np.where(zero, _INF, _hi(1.0 / np.where(zero, 1.0, self.lo)))
        return Interval(lo, hi)

    def square(self) -> Interval:
        """x², tight (non-negative) even when the interval contains 0.

        Returns
        -------
        Interval
            The range of x².

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        a, b = np.abs(self.lo), np.abs(self.hi)
        m = np.maximum(a, b)
        contains0 = (self.lo <= 0) & (self.hi >= 0)
        low = np.where(contains0, 0.0, _lo(np.minimum(a, b) ** 2))
        return Interval(np.maximum(low, 0.0), _hi(m * m))

    def sqrt(self) -> Interval:
        """√x of the non-negative part of the interval (x known to be ≥ 0).

        Returns
        -------
        Interval
            Outward-rounded √max(lo, 0), √hi.

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        return Interval(np.maximum(_lo(np.sqrt(np.maximum(self.lo, 0.0))), 0.0),
                        _hi(np.sqrt(np.maximum(self.hi, 0.0))))

    def abs(self) -> Interval:
        """|x|.

        Returns
        -------
        Interval
            The range of |x| (exact end points, no rounding needed).

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        a, b = np.abs(self.lo), np.abs(self.hi)
        contains0 = (self.lo <= 0) & (self.hi >= 0)
        return Interval(np.where(contains0, 0.0, np.minimum(a, b)), np.maximum(a, b))

    def exp(self) -> Interval:
        """exp(x) (monotone), padded by the libm allowance.

        Returns
        -------
        Interval
            [exp(lo)(1 − 2⁻⁴⁵), exp(hi)(1 + 2⁻⁴⁵)], outward-rounded.

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        with np.errstate(over="ignore"):
            lo = np.maximum(_lo(np.exp(self.lo) * (1.0 - 2 * LIBM_REL)), 0.0)
            hi = _hi(np.exp(self.hi) * (1.0 + 2 * LIBM_REL))
        return Interval(lo, hi)

    def sigmoid(self) -> Interval:
        """σ(x) = 1/(1 + e^{−x}) (monotone increasing).

        Returns
        -------
        Interval
            Enclosure within [0, 1].

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        e_hi = (-self).exp()        # exp(−x) over the interval
        lo = (1.0 + Interval(e_hi.hi, e_hi.hi)).reciprocal().lo
        hi = (1.0 + Interval(e_hi.lo, e_hi.lo)).reciprocal().hi
        return Interval(np.clip(lo, 0.0, 1.0), np.clip(hi, 0.0, 1.0))

    def _trig(self, shift: float) -> Interval:
        """sin(x + shift·π/2) over arbitrary widths (shift 0: sin, 1: cos)."""
        lo, hi = self.lo, self.hi
        f = np.sin if shift == 0 else np.cos
        vlo, vhi = f(lo), f(hi)
        out_lo = np.maximum(np.minimum(vlo, vhi) - 2 * LIBM_ABS, -1.0)
        out_hi = np.minimum(np.maximum(vlo, vhi) + 2 * LIBM_ABS, 1.0)
        # Extremes of sin(x + s) at x + s = π/2 + kπ; k from a conservative (slightly
        # widened) range, so a critical point near an end is counted as inside.
        half_pi = math.pi / 2
        offset = shift * half_pi
        width_ok = (hi - lo) < 6.0
        pad = 1e-9 * (1.0 + np.abs(lo) + np.abs(hi))
        k0 = np.ceil((lo - pad + offset - half_pi) / math.pi)
        k1 = np.floor((hi + pad + offset - half_pi) / math.pi)
        has_max = np.zeros(lo.shape, dtype=bool)
        has_min = np.zeros(lo.shape, dtype=bool)
        for j in range(4):                       # at most 3 critical points in width < 6
            k = k0 + j
            inside = k <= k1
            even = np.mod(k, 2) == 0             # k even: a maximum (+1), odd: minimum
            has_max |= inside & even
            has_min |= inside & ~even
        big = ~width_ok | (np.abs(lo) > LIBM_MAX_ARG) | (np.abs(hi) > LIBM_MAX_ARG)
        out_hi = np.where(has_max | big, 1.0, out_hi)
        out_lo = np.where(has_min | big, -1.0, out_lo)
        return Interval(out_lo, out_hi)

    def sin(self) -> Interval:
        """sin(x) over arbitrary widths.

        Returns
        -------
        Interval
            Enclosure within [−1, 1].

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        return self._trig(0)

    def cos(self) -> Interval:
        """cos(x) over arbitrary widths.

        Returns
        -------
        Interval
            Enclosure within [−1, 1].

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        return self._trig(1)


# --------------------------------------------------------------------------- affine forms
@dataclass(frozen=True)
class Affine:
    """Affine forms c + Σₖ aₖεₖ + e·u over B boxes with n shared noise symbols.

    Parameters
    ----------
    c : (B,) ndarray
        Central values.
    a : (B, n) ndarray
        Coefficients of the box coordinates ε ∈ [−1, 1]ⁿ.
    e : (B,) ndarray
        Radius (≥ 0) of the form's private error term.
    w : (B, n) ndarray or None
        Heuristic attribution of e to the coordinates (guides bisection; no bound uses it).

    Notes
    -----
    The represented set contains the exact value of the quantity for every point of the
    box. Operations take :class:`Affine` or floats (exact).
    """

    c: np.ndarray
    a: np.ndarray
    e: np.ndarray
    w: np.ndarray | None = None

    def weights(self) -> np.ndarray:
        """Attribution of e to the coordinates (B, n): a heuristic for bisection only.

        Returns
        -------
        (B, n) ndarray
            Non-negative weights whose sum is about e; never used in a bound.

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        return np.zeros_like(self.a) if self.w is None else self.w

    def _share(self) -> np.ndarray:
        """Each coordinate's share of the form's radius (heuristic)."""
        raw = np.abs(self.a) + self.weights()
        total = np.sum(raw, axis=1, keepdims=True)
        return raw / np.where(total > 0, total, 1.0)

    @classmethod
    def variables(cls, mid: np.ndarray, rad: np.ndarray) -> list[Affine]:
        """The box coordinates as forms: xₖ = midₖ + radₖ εₖ.

        Parameters
        ----------
        mid, rad : (B, n) ndarray
            Centre and (rigorous) half-width of each box.

        Returns
        -------
        list of Affine
            n forms.

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        B, n = mid.shape
        out = []
        for k in range(n):
            a = np.zeros((B, n))
            a[:, k] = rad[:, k]
            out.append(cls(mid[:, k].copy(), a, np.zeros(B)))
        return out

    @classmethod
    def from_interval(cls, iv: Interval, n: int) -> Affine:
        """A form with no shared terms enclosing an interval.

        Parameters
        ----------
        iv : Interval
            (B,) intervals.
        n : int
            Number of noise symbols.

        Returns
        -------
        Affine
            c = midpoint, e ≥ half-width (rounded up).

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        lo, hi = np.broadcast_arrays(iv.lo, iv.hi)
        finite = np.isfinite(lo) & np.isfinite(hi)
        c = np.where(finite, 0.5 * lo + 0.5 * hi, 0.0)
        e = np.where(finite, np.maximum(_hi(hi - c), _hi(c - lo)), _INF)
        return cls(c, np.zeros((c.size, n)), e)

    @classmethod
    def constant(cls, value, like: Affine) -> Affine:
        """A real constant (Python or SymPy number) as a form shaped like ``like``.

        Parameters
        ----------
        value : float or sympy.Number
            The constant.
        like : Affine
            Supplies B and n.

        Returns
        -------
        Affine
            c = float(value), e = one ulp of it (0 for a float that is exact).

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        B = like.c.size
        if isinstance(value, float | int) and float(value) == value:
            e = 0.0
            v = float(value)
        else:
            v = float(value)
            e = abs(_hi(v) - v) + TINY
        return cls(np.full(B, v), np.zeros_like(like.a), np.full(B, e))

    # ---------------------------------------------------------------- basic properties
    @property
    def n(self) -> int:
        """int : number of shared noise symbols."""
        return self.a.shape[1]

    def radius(self) -> np.ndarray:
        """Rigorous upper bound on |x − c| over the box.

        Returns
        -------
        (B,) ndarray
            up(Σ|aₖ| + e).

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        return up(np.sum(np.abs(self.a), axis=1) + self.e)

    def interval(self) -> Interval:
        """The range [c − r, c + r], outward-rounded.

        Returns
        -------
        Interval
            Enclosure of the form's values.

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        r = self.radius()
        return Interval(_lo(self.c - r), _hi(self.c + r))

    def upper(self) -> np.ndarray:
        """Rigorous upper bound of the form over the box.

        Returns
        -------
        (B,) ndarray
            nextafter(c + r, inf).

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        return self.interval().hi

    def _rounding(self, c: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Rounding allowance of freshly computed c and a (each from ≤ 3 roundings)."""
        return COEFF_REL * (np.abs(c) + np.sum(np.abs(a), axis=1))

    # ---------------------------------------------------------------- arithmetic
    def _coerce(self, other) -> Affine | None:
        return other if isinstance(other, Affine) else None

    def __add__(self, other) -> Affine:
        o = self._coerce(other)
        if o is None:
            s = float(other)
            c = self.c + s
            return Affine(c, self.a, up(self.e + COEFF_REL * np.abs(c)), self.w)
        c, a = self.c + o.c, self.a + o.a
        return Affine(c, a, up(self.e + o.e + self._rounding(c, a)),
                      self.weights() + o.weights())

    __radd__ = __add__

    def __neg__(self) -> Affine:
        return Affine(-self.c, -self.a, self.e, self.w)

    def __sub__(self, other) -> Affine:
        return self + (-other if isinstance(other, Affine) else -float(other))

    def __rsub__(self, other) -> Affine:
        return (-self) + other

    def scale(self, s) -> Affine:
        """Multiply by exact floats s (a scalar or one per box).

        Parameters
        ----------
        s : float or (B,) ndarray
            Exact factors.

        Returns
        -------
        Affine
            s·x.

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        s = np.asarray(s, dtype=float)
        c = self.c * s
        a = self.a * (s[..., None] if s.ndim else s)
        w = self.weights() * (np.abs(s)[..., None] if s.ndim else abs(float(s)))
        return Affine(c, a, up(self.e * np.abs(s) + self._rounding(c, a)), w)

    def __mul__(self, other) -> Affine:
        o = self._coerce(other)
        if o is None:
            return self.scale(float(other))
        c = self.c * o.c
        a = self.c[:, None] * o.a + o.c[:, None] * self.a
        sum_a, sum_b = np.sum(np.abs(self.a), axis=1), np.sum(np.abs(o.a), axis=1)
        rx, ry = sum_a + self.e, sum_b + o.e
        e = (np.abs(self.c) * o.e + np.abs(o.c) * self.e + rx * ry
             + COEFF_REL * (np.abs(c) + np.abs(self.c) * sum_b + np.abs(o.c) * sum_a))
        wx, wy = self.weights(), o.weights()
        w = (np.abs(self.c)[:, None] * wy + np.abs(o.c)[:, None] * wx
             + 0.5 * ((np.abs(self.a) + wx) * ry[:, None] + rx[:, None] * (np.abs(o.a) + wy)))
        return Affine(c, a, up(e), w)

    __rmul__ = __mul__

    def square(self) -> Affine:
        """x², with the quadratic part d² ∈ [0, R²] centred at R²/2.

        Returns
        -------
        Affine
            Enclosure of x².

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        sum_a = np.sum(np.abs(self.a), axis=1)
        R = up(sum_a + self.e)
        h = 0.5 * R * R
        c = self.c * self.c + h
        a = (2.0 * self.c)[:, None] * self.a
        e = (2.0 * np.abs(self.c) * self.e + h + 2.0**-50 * R * R
             + COEFF_REL * (np.abs(c) + 2.0 * np.abs(self.c) * sum_a))
        wx = self.weights()
        w = 2.0 * np.abs(self.c)[:, None] * wx + 0.5 * R[:, None] * (np.abs(self.a) + wx)
        return Affine(c, a, up(e), w)

    def _linear(self, alpha: np.ndarray, zeta: np.ndarray, delta: np.ndarray) -> Affine:
        """α x + ζ ± δ: the linear approximation of a function with remainder ≤ δ."""
        c = alpha * self.c + zeta
        a = alpha[:, None] * self.a
        e = np.abs(alpha) * self.e + delta + self._rounding(c, a)
        w = np.abs(alpha)[:, None] * self.weights() + delta[:, None] * self._share()
        return Affine(c, a, up(e), w)

    def _choose(self, approx: Affine, hull: Interval) -> Affine:
        """Per box, the linear approximation, or the plain range where its whole radius is
        below the approximation's remainder alone (the linear part is then worthless)."""
        plain = Affine.from_interval(hull, self.n)
        use = plain.e < approx.e
        if not use.any():
            return approx
        w_plain = np.where(np.isfinite(plain.e), plain.e, 0.0)[:, None] * self._share()
        return Affine(np.where(use, plain.c, approx.c),
                      np.where(use[:, None], plain.a, approx.a),
                      np.where(use, plain.e, approx.e),
                      np.where(use[:, None], w_plain, approx.weights()))

    def sin(self) -> Affine:
        """sin x: first-order Taylor at c, |remainder| ≤ R²/2 · min(1, |sin c| + R).

        Returns
        -------
        Affine
            Enclosure of sin x (or its plain range where narrower).

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        return self._trig(np.sin, np.cos, 1.0, Interval.sin)

    def cos(self) -> Affine:
        """cos x: first-order Taylor at c, |remainder| ≤ R²/2 · min(1, |cos c| + R).

        Returns
        -------
        Affine
            Enclosure of cos x (or its plain range where narrower).

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        return self._trig(np.cos, np.sin, -1.0, Interval.cos)

    def _trig(self, f, df, sign: float, interval_f) -> Affine:
        R = self.radius()
        value = f(self.c)
        slope = sign * df(self.c)
        # f(c + d) = f(c) + f'(c) d + f''(ξ) d²/2 with |f''(ξ)| = |f(ξ)| ≤ |f(c)| + |d|;
        # the float value and slope are off by ≤ LIBM_ABS each.
        curvature = np.minimum(1.0, np.abs(value) + LIBM_ABS + R)
        delta = up(LIBM_ABS + LIBM_ABS * R + 0.5 * R * R * curvature)
        approx = self._linear(slope, value - slope * self.c, delta)
        # the centre ζ = f(c) − α c is a float; its rounding is part of the remainder:
        approx = Affine(approx.c, approx.a, up(approx.e + COEFF_REL * (
            np.abs(value) + np.abs(slope * self.c))), approx.w)
        big = np.abs(self.c) + R > LIBM_MAX_ARG
        if big.any():
            approx = Affine(np.where(big, 0.0, approx.c), np.where(big[:, None], 0.0, approx.a),
                            np.where(big, 1.0, approx.e), approx.w)
        return self._choose(approx, interval_f(self.interval()))

    def sigmoid(self) -> Affine:
        """σ(x) = 1/(1 + e^{−x}): first-order Taylor, |remainder| ≤ 0.0963 R²/2.

        Returns
        -------
        Affine
            Enclosure of σ(x) (or its plain range where narrower).

        Notes
        -----
        Encloses the exact value for every input of the input set (see the module docstring).
        """
        R = self.radius()
        with np.errstate(over="ignore"):
            s = 1.0 / (1.0 + np.exp(-self.c))
        slope = s * (1.0 - s)
        # |σ(c) − s| ≤ 2⁻⁴⁷ + 2⁻⁵¹ (exp off by 2⁻⁴⁵ relative, |dσ/d log e^{−c}| ≤ 1/4,
        # three roundings); the float slope is then off σ'(c) by no more: 2⁻⁴⁵ covers both.
        err = 2.0**-45
        delta = up(err + err * R + 0.5 * SIGMOID_D2 * R * R)
        approx = self._linear(slope, s - slope * self.c, delta)
        approx = Affine(approx.c, approx.a, up(approx.e + COEFF_REL * (
            np.abs(s) + np.abs(slope * self.c))), approx.w)
        return self._choose(approx, self.interval().sigmoid())

    def reciprocal(self, lower=None) -> Affine:
        """1/x by the Chebyshev approximation on the range (which must exclude 0).

        Parameters
        ----------
        lower : (B,) ndarray or None
            A known lower bound of the exact x (e.g. from a sign-definite form of it); the
            range used is [max(lo, lower), hi].

        Returns
        -------
        Affine
            Enclosure of 1/x; error radius inf where the range contains 0.

        Notes
        -----
        On [a, b] ⊂ (0, ∞), α = −1/(ab) and g(x) = 1/x − αx is convex with global minimum
        2√(−α) over x > 0 and its maximum over [a, b] at an end; ζ is the midpoint of those
        two bounds and δ half their distance, each bound outward-rounded. A negative range
        uses 1/x = −1/(−x).
        """
        iv = self.interval()
        if lower is not None:
            iv = Interval(np.maximum(iv.lo, lower), np.maximum(iv.hi, lower))
        negative = iv.hi < 0
        lo = np.where(negative, -iv.hi, iv.lo)
        hi = np.where(negative, -iv.lo, iv.hi)
        bad = ~(lo > 0)
        a = np.where(bad, 1.0, lo)
        b = np.where(bad, 2.0, hi)
        alpha = -1.0 / (a * b)
        # upper bound of g at the ends: 1/a − α a (both terms ≥ 0)
        g_a = _hi(_hi(1.0 / a) + _hi(-alpha * a))
        g_b = _hi(_hi(1.0 / b) + _hi(-alpha * b))
        g_max = np.maximum(g_a, g_b)
        g_min = _lo(2.0 * _lo(np.sqrt(_lo(-alpha))))
        zeta = 0.5 * (g_max + g_min)
        delta = up(np.maximum(_hi(g_max - zeta), _hi(zeta - g_min)))
        sign = np.where(negative, -1.0, 1.0)
        # for a negative range: 1/x = −(α(−x) + ζ) = α x − ζ
        out = self._linear(alpha, sign * zeta, delta)
        if bad.any():
            out = Affine(np.where(bad, 0.0, out.c), np.where(bad[:, None], 0.0, out.a),
                         np.where(bad, _INF, out.e), out.w)
        return out

    def __truediv__(self, other) -> Affine:
        if isinstance(other, Affine):
            return self * other.reciprocal()
        return self * (1.0 / Affine.constant(float(other), self))

    def __rtruediv__(self, other) -> Affine:
        return self.reciprocal() * float(other)

    def sqrt(self) -> Affine:
        """√x of a quantity known to be ≥ 0 (the range is clipped at 0), by the chord.

        Returns
        -------
        Affine
            Enclosure of √x.

        Notes
        -----
        On [a, b], λ = 1/(√a + √b) and g(x) = √x − λx is concave with global maximum
        1/(4λ) over x ≥ 0 and its minimum over [a, b] at an end.
        """
        iv = self.interval()
        a = np.maximum(iv.lo, 0.0)
        b = np.maximum(iv.hi, a)
        sa, sb = np.sqrt(a), np.sqrt(b)
        flat = ~(sb > 0)
        lam = 1.0 / np.where(flat, 1.0, sa + sb)
        g_max = _hi(_hi(0.25 / lam) * (1.0 + 2.0**-50))
        g_a = _lo(_lo(sa) - _hi(lam * a))
        g_b = _lo(_lo(np.sqrt(b)) - _hi(lam * b))
        g_min = np.minimum(g_a, g_b)
        zeta = 0.5 * (g_max + g_min)
        delta = up(np.maximum(_hi(g_max - zeta), _hi(zeta - g_min)))
        out = self._linear(lam, zeta, delta)
        hull = iv.sqrt()
        return self._choose(out, hull)

    def abs(self) -> Affine:
        """|x|: x, −x, or the chord approximation where the range straddles 0.

        Returns
        -------
        Affine
            Enclosure of |x|.

        Notes
        -----
        On [a, b] ∋ 0, λ = (a + b)/(b − a) clipped to [−1, 1]; h(x) = |x| − λx ∈ [0, H]
        with H = max(−a(1 + λ), b(1 − λ)).
        """
        iv = self.interval()
        a, b = iv.lo, iv.hi
        straddle = (a < 0) & (b > 0)
        denom = np.where(straddle, b - a, 1.0)
        lam = np.clip((a + b) / denom, -1.0, 1.0)
        lam = np.where(straddle, lam, np.where(b <= 0, -1.0, 1.0))
        H = np.where(straddle, np.maximum(_hi(-a * _hi(1.0 + lam)), _hi(b * _hi(1.0 - lam))),
                     0.0)
        H = np.maximum(H, 0.0)
        half = 0.5 * H
        return self._linear(lam, half, up(half))
