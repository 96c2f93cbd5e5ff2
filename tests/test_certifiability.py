"""Tests of flnn_sym/certify/certifiability.py: the LP lower bound holds for every W, and the
closure
bound proves that no Theorem 1 certificate closes on the default scenario's boxes, but does
not claim it where a certificate can close."""

import dataclasses
import math
from fractions import Fraction

import mpmath
import numpy as np
import pytest

from flnn_sym.certify import certifiability as cf
from flnn_sym.certify.samples import SampleSet, sample_set
from flnn_sym.design.controller import controller_design

iv = mpmath.iv


def _synthetic(phi: np.ndarray, f: np.ndarray) -> SampleSet:
    K = phi.shape[1]
    return SampleSet(t=np.zeros(K), x=np.zeros((4, K)), p=np.ones((9, K)),
                       source=np.zeros(K, np.int8), d_corners=np.zeros((1, 2)), phi=phi,
                       f=f[None], x_box=np.ones(4), t_final=1.0)


def _exact_evaluator(samples):
    def evaluate(corner, index):
        return ([iv.mpf(float(v)) for v in samples.f[corner, :, index]],
                [iv.mpf(float(v)) for v in samples.phi[:, index]])
    return evaluate


@pytest.mark.fast
def test_lp_bound_of_points_on_a_circle():
    """φ ≡ 1: min over W of max ‖f_k − W‖ is the radius of the smallest enclosing circle."""
    angles = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    f = 3.0 * np.stack([np.cos(angles), np.sin(angles)]) + np.array([[1.0], [-2.0]])
    samples = _synthetic(np.ones((1, 64)), f)
    bound = cf.residual_lower_bound(samples, evaluate=_exact_evaluator(samples))
    assert bound.b <= 3.0                                  # never above the true min-max
    assert bound.b >= 3.0 * np.cos(np.pi / cf.DIRECTIONS) - 1e-9
    assert bound.r < 1e-9


@pytest.mark.fast
def test_bound_holds_for_every_W(rng):
    phi = rng.uniform(0, 1, (5, 300))
    f = rng.normal(0, 4, (2, 300))
    samples = _synthetic(phi, f)
    bound = cf.residual_lower_bound(samples, evaluate=_exact_evaluator(samples))
    for scale in (0.0, 0.1, 1.0, 10.0, 100.0):
        for _ in range(20):
            W = rng.normal(0, scale, (5, 2))
            worst = samples.residuals(W).max()
            assert worst >= bound.b - bound.r * np.linalg.norm(W) - 1e-12


@pytest.mark.fast
def test_a_tampered_bound_is_refuted_by_some_W(rng):
    """The same test catches a claimed b above the min-max: the LP's own W beats it."""
    phi = rng.uniform(0, 1, (5, 300))
    f = rng.normal(0, 4, (2, 300))
    samples = _synthetic(phi, f)
    bound = cf.residual_lower_bound(samples, evaluate=_exact_evaluator(samples))
    from scipy.optimize import minimize

    W = minimize(lambda w: samples.residuals(w.reshape(5, 2)).max(), np.zeros(10),
                 method="Nelder-Mead", options={"maxiter": 20000, "xatol": 1e-10}).x
    assert samples.residuals(W.reshape(5, 2)).max() < 1.1 * bound.b   # the bound is near-tight


@pytest.fixture(scope="module")
def default_design(paper_scenario, paper_bounds):
    return controller_design(paper_scenario, c0=paper_bounds.c0, m=paper_bounds.m)


@pytest.mark.parametrize("scale", [0.125, 1.0, 4.0])
def test_theorem1_cannot_close_on_the_default_scenario(paper_scenario, default_design, scale):
    box = tuple(scale * v for v in paper_scenario.verify.x_box)
    scenario = dataclasses.replace(paper_scenario, verify=dataclasses.replace(
        paper_scenario.verify, x_box=box, samples=256))
    samples = sample_set(scenario, default_design)
    bound = cf.residual_lower_bound(samples, evaluate=cf.model_evaluator(
        samples, scenario=scenario, design=default_design))
    # the bound is at most the best W's sampled residual, and far above zero
    assert 0 < bound.b <= bound.lp_value * (1 + 1e-9) + 1e-9
    closure = cf.closure_lower_bound(bound, design=default_design,
                                     Q=np.array(paper_scenario.theorem1.Q), x_box=box)
    assert closure.closes_impossible is True
    assert closure.worst_axis == 2 and closure.ratio > 10


def test_closure_is_not_claimed_impossible_where_it_can_close(paper_scenario, default_design):
    """A model error the network represents exactly (b = 0) on a large box closes."""
    phi = np.ones((9, 10))
    samples = _synthetic(phi, np.zeros((2, 10)))
    bound = cf.residual_lower_bound(samples, evaluate=_exact_evaluator(samples))
    assert bound.b == 0
    closure = cf.closure_lower_bound(bound, design=default_design,
                                     Q=np.array(paper_scenario.theorem1.Q),
                                     x_box=(10.0, 10.0, 30.0, 30.0))
    assert closure.closes_impossible is False
    # and on a tiny box ν c₀ alone rules it out (the audit's δ/λ ≥ 1.47)
    tiny = cf.closure_lower_bound(bound, design=default_design,
                                  Q=np.array(paper_scenario.theorem1.Q),
                                  x_box=(0.5, 0.5, 1.5, 1.5))
    assert tiny.closes_impossible is True and tiny.level > 1.0



@pytest.mark.fast
def test_a_solver_that_fails_falls_back_and_the_bound_still_holds(rng, monkeypatch):
    """HiGHS's default solver can stop with numerical difficulties (status 4); the LP is then
    solved by the next solver, and a round no solver solves ends the constraint generation
    with the last round's duals: the bound still holds for every W."""
    import functools

    import scipy.optimize

    phi = rng.uniform(0, 1, (5, 400))
    f = rng.normal(0, 4, (2, 400))
    samples = _synthetic(phi, f)
    linprog, calls = scipy.optimize.linprog, []
    # small working sets, so that the constraint generation takes several rounds
    monkeypatch.setattr(cf, "_solve_lp", functools.partial(cf._solve_lp, start=8, add=8))
    reference = cf.residual_lower_bound(samples, evaluate=_exact_evaluator(samples))

    def failing(fails):
        def solve(*args, method, **kwargs):
            calls.append(method)
            result = linprog(*args, method=method, **kwargs)
            if fails(method):
                result.status, result.message = 4, "numerical difficulties"
            return result
        return solve

    def holds(bound):
        return all(samples.residuals(W).max() >= bound.b - bound.r * np.linalg.norm(W) - 1e-12
                   for W in rng.normal(0, 1.0, (50, 5, 2)))

    monkeypatch.setattr(scipy.optimize, "linprog", failing(lambda m: m == "highs"))
    bound = cf.residual_lower_bound(samples, evaluate=_exact_evaluator(samples))
    assert len(calls) > 4 and calls[:4] == ["highs", "highs-ipm"] * 2
    assert bound.b == pytest.approx(reference.b, rel=1e-6) and holds(bound)
    calls.clear()          # the second round fails with every solver: the first one's duals
    monkeypatch.setattr(scipy.optimize, "linprog", failing(lambda m: len(calls) > 1))
    early = cf.residual_lower_bound(samples, evaluate=_exact_evaluator(samples))
    assert calls == ["highs", *cf.LP_METHODS]
    assert 0 < early.b < reference.b and holds(early)
    calls.clear()
    monkeypatch.setattr(scipy.optimize, "linprog", failing(lambda m: True))
    with pytest.raises(ArithmeticError, match="every HiGHS solver"):
        cf.residual_lower_bound(samples, evaluate=_exact_evaluator(samples))


def _closure_level_reference(bound, *, design, Q, cells):
    """The least δ(γ_b)/λ(γ_a) over the cells, with mpmath.iv objects operation by operation
    (the context's own conversions and rounding), to compare the fast loop against."""
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    P = np.asarray(design.P, dtype=float)

    def frac(value):
        return iv.mpf(value.numerator) / value.denominator

    lam_Q = cf._rayleigh(np.asarray(Q, dtype=float), 0)
    lamQ, lamP = frac(lam_Q), frac(cf._rayleigh(P, -1))
    lamF = frac(1 / cf._rayleigh(np.asarray(design.F, dtype=float), 0))
    kap = frac(Fraction(float(design.kappa)))
    cnu = frac(Fraction(float(design.nu)) * Fraction(float(design.c0)))
    pb, bb, rr = (frac(cf._spectral_lower(P @ B)), frac(max(Fraction(bound.b), 0)),
                  frac(Fraction(bound.r)))
    edges = [float(lam_Q) * (0.5 * (1 + math.tanh(z))) for z in np.linspace(-12, 12, cells + 1)]
    edges[0], edges[-1] = 0.0, math.nextafter(float(lam_Q), math.inf)
    best = None
    for g_a, g_b in zip(edges[:-1], edges[1:], strict=True):
        ga, gb = iv.mpf(float(g_a)), iv.mpf(float(g_b))
        rho = pb / gb
        delta = kap * rho * bb**2 / (2 * (kap + rho * rr**2)) + cnu
        lam_upper = min(((lamQ - ga) / lamP).b, (kap / lamF).b)
        if lam_upper <= 0:
            continue
        ratio = (delta / iv.mpf(lam_upper)).a
        best = ratio if best is None else min(best, ratio)
    return float(best)


@pytest.mark.fast
@pytest.mark.parametrize("b, r", [(74.41, 1e-9), (3.0, 0.7), (1e-3, 40.0)])
def test_closure_level_is_the_interval_arithmetic_one(paper_scenario, default_design, b, r):
    """The closure bound's loop over γ works on mpmath's endpoint pairs directly: its level
    must be the one mpmath.iv computes operation by operation, to the last bit."""
    bound = cf.ResidualLowerBound(b=b, r=r, lp_value=b, support=(), samples=1, directions=32)
    Q = paper_scenario.matrix("theorem1.Q")
    cells = 400
    got = cf.closure_lower_bound(bound, design=default_design, Q=Q,
                                 x_box=paper_scenario.verify.x_box, cells=cells)
    want = _closure_level_reference(bound, design=default_design, Q=Q, cells=cells)
    assert got.level == math.nextafter(want, 0.0)     # rounded down once more
