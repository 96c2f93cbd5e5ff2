"""Tests of flnn_sym/proof/tape.py: the interval replay of a CasADi SX function encloses the exact
value, at points and over boxes, and refuses what it cannot enclose."""

import casadi as ca
import mpmath
import numpy as np
import pytest

from flnn_sym.certify.samples import model_error_function
from flnn_sym.proof import tape

iv = mpmath.iv


def _contains(interval, value) -> bool:
    return interval.a <= value <= interval.b


@pytest.mark.fast
def test_widened_constants_contain_what_they_round():
    assert _contains(tape.widen(np.pi), mpmath.mpf(mpmath.pi))
    assert tape.widen(3.0).a == tape.widen(3.0).b == 3
    x = ca.SX.sym("x")
    fn = tape.interval_function(ca.Function("s", [x], [ca.sin(np.pi * x)]))
    assert _contains(fn([1.0])[0][0], 0)      # sin(π) = 0 exactly; sin(fl(π)) is not 0
    assert not np.sin(np.pi) == 0


@pytest.mark.fast
def test_box_enclosures_contain_every_sample(rng):
    x = ca.SX.sym("x", 2)
    expr = ca.vertcat(ca.sin(x[0]) * x[1] + ca.exp(-x[0]) / (1 + x[1] ** 2),
                      ca.sqrt(ca.fabs(x[0]) + 1) - ca.cos(x[0] - x[1]) ** 2, x[0] / 3)
    fn = ca.Function("g", [x], [expr])
    F = tape.interval_function(fn)
    for _ in range(40):
        lo = rng.uniform(-3, 3, 2)
        hi = lo + rng.uniform(0, 2, 2)
        box = [iv.mpf([a, b]) for a, b in zip(lo, hi, strict=True)]
        out = F(box)[0]
        for point in rng.uniform(lo, hi, (50, 2)):
            value = np.array(fn(point)).ravel()
            for enclosure, v in zip(out, value, strict=True):
                assert enclosure.a - 1e-12 <= v <= enclosure.b + 1e-12


@pytest.mark.fast
def test_a_wrong_rule_is_caught_by_the_enclosure_test(monkeypatch, rng):
    x = ca.SX.sym("x")
    fn = ca.Function("s", [x], [ca.sin(x)])
    monkeypatch.setitem(tape._UNARY, ca.OP_SIN, lambda a: iv.cos(a))
    F = tape.interval_function(fn)
    point = 0.3
    assert not _contains(F([point])[0][0], float(np.sin(point)))


@pytest.mark.fast
def test_unsupported_and_mx_functions_are_refused():
    x = ca.SX.sym("x")
    with pytest.raises(NotImplementedError, match="OP_ERF"):
        tape.interval_function(ca.Function("e", [x], [ca.erf(x)]))
    y = ca.MX.sym("y")
    with pytest.raises(ValueError, match="SX function"):
        tape.interval_function(ca.Function("m", [y], [2 * y]))


def test_model_error_enclosure_contains_the_float_model(paper_scenario, paper_bounds, rng):
    from flnn_sym.design.controller import controller_design

    design = controller_design(paper_scenario, c0=paper_bounds.c0, m=paper_bounds.m)
    fn = model_error_function(paper_scenario.flnn, paper_scenario.trajectory)
    F = tape.interval_function(fn)
    k = [float(v) for v in np.asarray(design.constants()).ravel()]
    lo, hi = paper_scenario.uncertainty.lower(), paper_scenario.uncertainty.upper()
    for _ in range(20):
        t = rng.uniform(0, 20)
        x = rng.uniform(-1, 1, 4) * np.array([0.5, 0.5, 1.5, 1.5])
        p = rng.uniform(lo, hi)
        d = rng.uniform(0, 1, 2)
        f_iv, phi_iv = F([t], x, p, d, k)
        f, phi = (np.array(v).ravel() for v in fn(t, x, p, d, k))
        for enclosure, v in zip(f_iv + phi_iv, np.concatenate([f, phi]), strict=True):
            assert _contains(enclosure, v)
            assert float(enclosure.delta) <= 1e-9 * max(1.0, abs(v))
