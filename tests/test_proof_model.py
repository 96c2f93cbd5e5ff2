"""The box model of f and φ (flnn_sym/proof/model.py).

The point evaluator must agree with the CasADi model of flnn_sym.certify.samples (a different
code path: the derived dynamics, the controller's outputs function), and the affine box
model must enclose the point model on random sub-boxes of S.
"""

from __future__ import annotations

import numpy as np
import pytest

from flnn_sym.certify.samples import model_error_function
from flnn_sym.design.controller import controller_design
from flnn_sym.proof.model import (
    evaluate_boxes,
    evaluate_points,
    period_of,
    proof_set,
    time_domain,
)
from flnn_sym.scenario import PARAM_NAMES, load_scenario

AGREEMENT_ATOL = 1e-10
"""Point model vs CasADi model: both double precision, |f| ≲ 1e3."""


@pytest.fixture(scope="module")
def scenario():
    return load_scenario()


def _arm(scenario, ps, x):
    p = scenario.robot_true.vector().copy()
    k = len(ps.time.names) + 4
    for i, name in enumerate(ps.varying):
        p[PARAM_NAMES.index(name)] = x[k + i]
    for name, value in ps.fixed.items():
        p[PARAM_NAMES.index(name)] = value
    return p


def test_point_model_agrees_with_casadi_model(scenario):
    ps = proof_set(scenario, time="horizon")
    rng = np.random.default_rng(0)
    X = ps.lower + (ps.upper - ps.lower) * rng.random((60, ps.n))
    f, phi = evaluate_points(ps, X)
    fn = model_error_function(scenario.flnn, scenario.trajectory)
    k = controller_design(scenario).constants()
    for i in range(X.shape[0]):
        for c, d in enumerate(ps.d_corners):
            fc, ph = fn(X[i, 0], X[i, 1:5], _arm(scenario, ps, X[i]), d, k)
            np.testing.assert_allclose(np.array(fc).ravel(), f[c, :, i], rtol=0,
                                       atol=AGREEMENT_ATOL)
            np.testing.assert_allclose(np.array(ph).ravel(), phi[:, i], rtol=0,
                                       atol=AGREEMENT_ATOL)


@pytest.mark.fast
@pytest.mark.parametrize("time", ["horizon", "phases"])
def test_box_model_encloses_point_model(scenario, time):
    ps = proof_set(scenario, time=time)
    rng = np.random.default_rng(1)
    B, K = 40, 30
    width = ps.upper - ps.lower
    centre = ps.lower + width * rng.random((B, ps.n))
    half = width * rng.choice([1e-4, 1e-2, 0.05], (B, 1))
    lo = np.maximum(centre - half, ps.lower)
    hi = np.minimum(centre + half, ps.upper)
    W = rng.normal(0, 10, (9, 2))
    bm = evaluate_boxes(ps, lo, hi, W)
    for b in range(B):
        X = lo[b] + (hi[b] - lo[b]) * rng.random((K, ps.n))
        X = np.vstack([X, lo[b], hi[b]])
        f, phi = evaluate_points(ps, X)
        for c in range(len(ps.d_corners)):
            for j in range(2):
                iv = bm.f[c][j].interval()
                assert np.all(iv.lo[b] <= f[c, j]) and np.all(f[c, j] <= iv.hi[b])
        for i, form in enumerate(bm.phi):
            iv = form.interval()
            assert np.all(iv.lo[b] <= phi[i]) and np.all(phi[i] <= iv.hi[b])
        fit = W.T @ phi
        for j in range(2):
            iv = bm.fit[j].interval()
            assert np.all(iv.lo[b] <= fit[j]) and np.all(fit[j] <= iv.hi[b])


@pytest.mark.fast
def test_periods_are_detected_and_verified(scenario):
    import sympy as sp

    from flnn_sym.expressions import T
    td = time_domain(scenario, "auto")
    assert td.kind == "phases"
    assert sp.simplify(sp.sympify(td.periods[0]) - 2 * sp.pi) == 0
    assert float(sp.sympify(td.periods[1])) in (2.0, 4.0)     # sin² has period 1, cos(πt/2) 4
    assert td.upper[0] >= 2 * np.pi and td.upper[1] >= 4.0
    assert period_of([T, sp.sin(T)]) is None                  # t is not periodic
    assert period_of([sp.sin(T), sp.sin(sp.sqrt(2) * T)]) is None   # incommensurate
    assert period_of([sp.sin(3 * T), sp.cos(2 * T)]) == 2 * sp.pi
    td = time_domain(scenario, "horizon")
    assert td.kind == "horizon" and "no claim" in td.statement
