"""Outward-rounded interval and affine arithmetic (flnn_sym/proof/intervals.py).

Every primitive must enclose the exact range: checked against exact rational arithmetic
(``fractions``) for + − × ÷ x² √ and against 40-digit mpmath for the transcendental ones, at
the end points, at interior points and at the critical points of sin and cos, on thousands
of random boxes. Deliberately broken primitives (no outward rounding, a wrong monotonicity)
must fail the same checks.
"""

from __future__ import annotations

import math
from fractions import Fraction

import mpmath
import numpy as np
import pytest

from flnn_sym.proof.intervals import Affine, Interval

mpmath.mp.dps = 40
BOXES = 1000


def _random_boxes(rng, n, low=-5.0, high=5.0, positive=False):
    a = rng.uniform(low, high, n)
    w = rng.exponential(1.0, n) * rng.choice([1e-12, 1e-6, 1e-2, 1.0, 4.0], n)
    if positive:
        a = np.abs(a) + 1e-3
    # adversarial end points: values that are not exact in binary (0.1, 0.2, ...)
    a[: n // 10] = rng.choice([0.1, 0.2, 0.3, 1.0 / 3.0, 0.7, 2.0 / 3.0], n // 10)
    return Interval(a, a + w)


def _points(iv: Interval, i: int, k: int = 3):
    lo, hi = float(iv.lo[i]), float(iv.hi[i])
    return [lo, hi] + [lo + (hi - lo) * j / (k + 1) for j in range(1, k + 1)]


def _check_exact(op, exact, rng, positive=(False, False), unary=False):
    """op on random boxes contains exact(x, y) (Fractions) at end and interior points."""
    x = _random_boxes(rng, BOXES, positive=positive[0])
    y = _random_boxes(rng, BOXES, positive=positive[1])
    out = op(x) if unary else op(x, y)
    bad = 0
    for i in range(BOXES):
        lo, hi = Fraction(float(out.lo[i])), Fraction(float(out.hi[i]))
        ys = [None] if unary else _points(y, i, 1)
        for xv in _points(x, i, 1):
            for yv in ys:
                v = exact(Fraction(xv)) if unary else exact(Fraction(xv), Fraction(yv))
                if not (lo <= v <= hi):
                    bad += 1
    return bad


@pytest.mark.fast
@pytest.mark.parametrize("name, op, exact, positive", [
    ("add", lambda x, y: x + y, lambda a, b: a + b, (False, False)),
    ("sub", lambda x, y: x - y, lambda a, b: a - b, (False, False)),
    ("mul", lambda x, y: x * y, lambda a, b: a * b, (False, False)),
    ("div", lambda x, y: x / y, lambda a, b: a / b, (False, True)),
])
def test_binary_operations_enclose_exact_results(name, op, exact, positive):
    assert _check_exact(op, exact, np.random.default_rng(1), positive) == 0


@pytest.mark.fast
def test_square_and_sqrt_enclose_exact_results():
    rng = np.random.default_rng(2)
    assert _check_exact(Interval.square, lambda a: a * a, rng, unary=True) == 0
    x = _random_boxes(rng, BOXES, positive=True)
    out = x.sqrt()
    for i in range(BOXES):
        lo, hi = Fraction(float(out.lo[i])), Fraction(float(out.hi[i]))
        for v in _points(x, i, 1):
            assert lo * lo <= Fraction(v) <= hi * hi


def _check_mp(method, fn, rng, critical=()):
    x = _random_boxes(rng, BOXES)
    out = getattr(x, method)()
    bad = 0
    for i in range(BOXES):
        lo, hi = mpmath.mpf(float(out.lo[i])), mpmath.mpf(float(out.hi[i]))
        pts = [mpmath.mpf(p) for p in _points(x, i)]
        for c0, period in critical:       # critical points inside the box
            k = math.ceil((x.lo[i] - c0) / period)
            while c0 + k * period <= x.hi[i]:
                pts.append(mpmath.mpf(c0) + k * mpmath.mpf(period))
                k += 1
        for p in pts:
            v = fn(p)
            if not (lo <= v <= hi):
                bad += 1
    return bad


@pytest.mark.fast
@pytest.mark.parametrize("method, fn, critical", [
    ("sin", mpmath.sin, ((math.pi / 2, math.pi),)),
    ("cos", mpmath.cos, ((0.0, math.pi),)),
    ("exp", mpmath.exp, ()),
    ("sigmoid", lambda v: 1 / (1 + mpmath.exp(-v)), ()),
    ("abs", abs, ((0.0, 1e300),)),
])
def test_transcendental_enclose_true_range(method, fn, critical):
    assert _check_mp(method, fn, np.random.default_rng(3), critical) == 0


class _NoOutwardRounding(Interval):
    def __add__(self, other):
        o = Interval._as(other)
        return _NoOutwardRounding(self.lo + o.lo, self.hi + o.hi)


class _MonotoneCos(Interval):
    def cos(self):
        a, b = np.cos(self.lo), np.cos(self.hi)
        return Interval(np.minimum(a, b), np.maximum(a, b))


class _DecreasingSigmoid(Interval):
    def sigmoid(self):
        s = super().sigmoid()
        return Interval(s.hi * 0 + 1 / (1 + np.exp(-self.lo)) - 1e-300,
                        1 / (1 + np.exp(-self.lo)))


@pytest.mark.fast
def test_broken_primitives_are_caught():
    rng = np.random.default_rng(1)
    x = _random_boxes(rng, BOXES)
    y = _random_boxes(rng, BOXES)
    broken = _NoOutwardRounding(x.lo, x.hi) + _NoOutwardRounding(y.lo, y.hi)
    misses = sum(
        not (Fraction(float(broken.lo[i])) <= Fraction(float(x.lo[i])) + Fraction(float(y.lo[i]))
             and Fraction(float(x.hi[i])) + Fraction(float(y.hi[i]))
             <= Fraction(float(broken.hi[i])))
        for i in range(BOXES))
    assert misses > 0
    assert _check_mp("cos", mpmath.cos, np.random.default_rng(3),
                     ((0.0, math.pi),)) == 0

    def check_class(cls, method, fn, critical=()):
        z = _random_boxes(np.random.default_rng(3), BOXES)
        out = getattr(cls(z.lo, z.hi), method)()
        bad = 0
        for i in range(BOXES):
            lo, hi = mpmath.mpf(float(out.lo[i])), mpmath.mpf(float(out.hi[i]))
            pts = [mpmath.mpf(p) for p in _points(z, i)]
            for c0, period in critical:
                k = math.ceil((z.lo[i] - c0) / period)
                while c0 + k * period <= z.hi[i]:
                    pts.append(mpmath.mpf(c0) + k * mpmath.mpf(period))
                    k += 1
            bad += sum(not (lo <= fn(p) <= hi) for p in pts)
        return bad

    assert check_class(_MonotoneCos, "cos", mpmath.cos, ((0.0, math.pi),)) > 0
    assert check_class(_DecreasingSigmoid, "sigmoid",
                       lambda v: 1 / (1 + mpmath.exp(-v))) > 0
    assert check_class(Interval, "cos", mpmath.cos, ((0.0, math.pi),)) == 0


def _random_forms(rng, B, n, scale):
    c = rng.uniform(-3, 3, B)
    a = rng.uniform(-1, 1, (B, n)) * scale
    e = rng.uniform(0, 1, B) * scale * 0.1
    return Affine(c, a, e)


def _form_value(f: Affine, i: int, eps, u):
    return (mpmath.mpf(float(f.c[i])) + sum(mpmath.mpf(float(f.a[i, k])) * eps[k]
                                            for k in range(f.n))
            + mpmath.mpf(float(f.e[i])) * u)


@pytest.mark.fast
@pytest.mark.parametrize("name", ["add", "mul", "square", "sin", "cos", "sigmoid",
                                  "reciprocal", "sqrt", "abs"])
def test_affine_operations_enclose(name):
    rng = np.random.default_rng(4)
    B, n = 150, 3
    x = _random_forms(rng, B, n, rng.choice([1e-3, 0.1, 1.0]))
    y = _random_forms(rng, B, n, 0.1)
    if name in ("reciprocal", "sqrt"):
        x = Affine(np.abs(x.c) + np.sum(np.abs(x.a), axis=1) + x.e + 0.05, x.a, x.e)
    ops = {"add": lambda: x + y, "mul": lambda: x * y, "square": x.square, "sin": x.sin,
           "cos": x.cos, "sigmoid": x.sigmoid, "reciprocal": x.reciprocal, "sqrt": x.sqrt,
           "abs": x.abs}
    exact = {"add": lambda a, b: a + b, "mul": lambda a, b: a * b,
             "square": lambda a, b: a * a, "sin": lambda a, b: mpmath.sin(a),
             "cos": lambda a, b: mpmath.cos(a),
             "sigmoid": lambda a, b: 1 / (1 + mpmath.exp(-a)),
             "reciprocal": lambda a, b: 1 / a, "sqrt": lambda a, b: mpmath.sqrt(a),
             "abs": lambda a, b: abs(a)}[name]
    out = ops[name]()
    iv = out.interval()
    for i in range(B):
        for _ in range(6):
            eps = [mpmath.mpf(float(v)) for v in rng.choice([-1.0, 1.0, 0.3], n)]
            ux, uy = (mpmath.mpf(float(v)) for v in rng.choice([-1.0, 1.0], 2))
            v = exact(_form_value(x, i, eps, ux), _form_value(y, i, eps, uy))
            # the result form at the same ε, with its own error term anywhere in [−1, 1]
            centre = _form_value(out, i, eps, 0)
            assert abs(v - centre) <= mpmath.mpf(float(out.e[i])), (name, i)
            assert mpmath.mpf(float(iv.lo[i])) <= v <= mpmath.mpf(float(iv.hi[i]))
