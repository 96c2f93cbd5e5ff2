"""Tests of the certificates of flnn_sym/certify (samples.py, fits.py, worst_case.py,
certificates.py, tightening.py, closure.py): exact arithmetic, the fits, the constants,
tightening."""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import numpy as np
import pytest
from tolerances import CLOSED_FORM_FIT_RTOL, DUALITY_GAP_RTOL, NUMERIC_RTOL

from flnn_sym.certify.certificates import theorem1_certificate, theorem1_numbers, theorem2_numbers
from flnn_sym.certify.closure import closure_extent, exact_level
from flnn_sym.certify.fits import _largest, fit_eta, fit_ideal_weights, pareto_front
from flnn_sym.certify.samples import (
    CORNER_TIMES,
    NESTED_SCALES,
    SampleSet,
    _evaluate,
    join_runs,
    model_error_function,
    sample_set,
)
from flnn_sym.certify.tightening import _thm1_bound_front, optimise_gamma, optimise_Q
from flnn_sym.certify.worst_case import (
    SEARCH_STARTS,
    _leading,
    cover_samples,
    fit_with_search,
    search_worst,
)
from flnn_sym.design.controller import controller_design
from flnn_sym.design.lyapunov_design import lyapunov_design
from flnn_sym.design.theorem import Theorem
from flnn_sym.simulation.simulate import simulate


@pytest.fixture(scope="module")
def design(paper_scenario, paper_bounds):
    return controller_design(paper_scenario)


@pytest.fixture(scope="module")
def samples(paper_scenario, design):
    return sample_set(paper_scenario, design)


def _synthetic(phi: np.ndarray, f: np.ndarray, x: np.ndarray | None = None) -> SampleSet:
    """A SampleSet with given features and model error (one disturbance corner)."""
    K = phi.shape[1]
    x = np.zeros((4, K)) if x is None else x
    return SampleSet(t=np.zeros(K), x=x, p=np.ones((9, K)), source=np.zeros(K, np.int8),
                       d_corners=np.ones((1, 2)), phi=phi, f=f[None], x_box=np.ones(4),
                       t_final=1.0)


# --------------------------------------------------------------------------- the fits
@pytest.mark.parametrize("kappa, rho, W_star, eps_star", [
    (1.0, 0.2, 0.5, 2.5),      # interior: W* = 3ρ/(κ + ρ) <= 1, ε = 3 − W*
    (0.1, 1.0, 1.0, 2.0),      # at the kink: W* = 1 balances both residuals
])
def test_weight_fit_matches_closed_form(kappa, rho, W_star, eps_star):
    """φ = 1, f ∈ {−1, 3}: ε(W) = max(|−1 − W|, |3 − W|), so the optimum is known."""
    phi = np.ones((1, 2))
    f = np.array([[-1.0, 3.0], [0.0, 0.0]])
    fit = fit_ideal_weights(_synthetic(phi, f), kappa=kappa, rho=rho)
    assert fit.W[0, 0] == pytest.approx(W_star, rel=CLOSED_FORM_FIT_RTOL)
    assert fit.W[0, 1] == pytest.approx(0.0, abs=CLOSED_FORM_FIT_RTOL)
    assert fit.eps_N == pytest.approx(eps_star, rel=CLOSED_FORM_FIT_RTOL)
    assert fit.optimal and fit.gap <= DUALITY_GAP_RTOL


def test_weight_fit_on_S_is_optimal_and_eps_is_the_true_maximum(samples, design):
    rho = _PB_squared(design)
    fit = fit_ideal_weights(samples, kappa=design.kappa, rho=rho)
    assert fit.optimal, fit.summary()
    assert 0 <= fit.gap <= DUALITY_GAP_RTOL
    assert fit.dual <= fit.objective
    residual = samples.residuals(fit.W)
    assert fit.eps_N == residual.max()
    # any other W is no better: the optimality check catches a perturbed solution
    for W in (np.zeros_like(fit.W), 1.01 * fit.W, fit.W + 0.1):
        eps = samples.residuals(W).max()
        assert 0.5 * design.kappa * np.sum(W**2) + 0.5 * rho * eps**2 > fit.objective


def _PB_squared(design) -> float:
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    return float(np.linalg.norm(design.P @ B)) ** 2


def test_eta_fit_holds_at_every_sample_and_is_optimal(samples):
    fit = fit_eta(samples)
    assert fit.optimal and fit.gap <= DUALITY_GAP_RTOL
    assert np.all(fit.eta >= 0)
    norm_f = np.sqrt(np.sum(samples.f**2, axis=1)).max(axis=0)
    r = np.linalg.norm(samples.x, axis=0)
    assert np.all(norm_f <= fit.eta[0] + fit.eta[1] * r + fit.eta[2] * r**2)
    assert fit.worst_excess <= 0


def test_eta_fit_synthetic_line():
    """‖f‖ = 1 + 2r exactly on r ∈ [0, 1]: η must dominate it and be no larger than needed."""
    r = np.linspace(0, 1, 101)
    x = np.vstack([r, np.zeros((3, r.size))])
    f = np.vstack([1 + 2 * r, np.zeros_like(r)])
    fit = fit_eta(_synthetic(np.ones((1, r.size)), f, x))
    eta = fit.eta[0] + fit.eta[1] * r + fit.eta[2] * r**2
    assert np.all(eta >= 1 + 2 * r)
    assert fit.objective <= 0.5 * (1 + 4) * (1 + CLOSED_FORM_FIT_RTOL)   # (1, 2, 0) is feasible


# --------------------------------------------------------------------------- samples of S
def test_sample_set_covers_S(paper_scenario, samples):
    counts = samples.counts()
    assert counts["sobol"] == len(NESTED_SCALES) * paper_scenario.verify.samples
    assert counts["corner"] == 16 * 4 * CORNER_TIMES       # x corners × arm corners × times
    assert counts["disturbance_corners"] == 4
    box = np.array(paper_scenario.verify.x_box)
    assert np.all(np.abs(samples.x) <= box[:, None])
    assert samples.t.min() >= 0 and samples.t.max() <= paper_scenario.simulation.t_final
    assert paper_scenario.uncertainty.contains(
        type(paper_scenario.robot_true).from_vector(samples.p[:, 0]))


def test_f_is_affine_in_the_disturbance(paper_scenario, design, samples):
    """The corners cover the range: f at the mid amplitude is the mean of the corners."""
    k = slice(0, 50)
    mid = np.array([[0.5, 0.5]])
    _, f_mid = _evaluate(paper_scenario, design, samples.t[k], samples.x[:, k],
                           samples.p[:, k], mid)
    corners = samples.d_corners
    assert np.allclose(corners.mean(axis=0), mid[0])
    assert np.allclose(f_mid[0], samples.f[:, :, k].mean(axis=0), rtol=NUMERIC_RTOL,
                       atol=NUMERIC_RTOL)


def test_model_error_is_the_closed_loop_f_of_5(paper_scenario, design):
    run = simulate(scenario=paper_scenario, controller="thm1", design=design, t_final=1.0)
    fn = model_error_function(paper_scenario.flnn, paper_scenario.trajectory)
    for i in (0, 37, 100):
        f, phi = fn(run.t[i], run.x[:, i], run.p, run.d, design.constants())
        assert np.allclose(np.array(f).ravel(), run.outputs["f"][:, i], rtol=NUMERIC_RTOL)
        assert np.allclose(np.array(phi).ravel(), run.outputs["phi"][:, i], rtol=NUMERIC_RTOL)


def test_runs_outside_S_are_not_joined(paper_scenario, design, samples):
    t = np.array([0.0, 1.0])
    x_in, x_out = np.zeros((4, 2)), np.full((4, 2), 10.0)
    arm = paper_scenario.robot_true.vector()
    heavy = arm.copy()
    heavy[1] = 100.0
    joined = join_runs(samples, paper_scenario, design,
                         ((t, x_in, arm), (t, x_out, arm), (t, x_in, heavy)))
    assert joined.counts()["run"] == samples.counts()["run"] + 2


# --------------------------------------------------------------------------- constants
def test_theorem1_numbers_are_18():
    n = theorem1_numbers(lam_min_Q=10, lam_max_P=20, lam_min_P=0.5, PB_norm=2, c0=3,
                           kappa=0.1, nu=0.05, lam_max_F_inv=0.05, lam_min_F_inv=0.05,
                           W_norm=4, eps_N=5)
    assert n["lam"] == pytest.approx(min(9 / 20, 0.1 / 0.05))
    assert n["delta"] == pytest.approx(0.5 * 0.1 * 16 + 0.5 * 4 * 25 + 0.05 * 3)
    assert n["x_bound"] == pytest.approx(math.sqrt(2 * n["delta"] / (n["lam"] * 0.5)))
    generalised = theorem1_numbers(lam_min_Q=10, lam_max_P=20, lam_min_P=0.5, PB_norm=2,
                                     c0=3, kappa=0.1, nu=0.05, lam_max_F_inv=0.05,
                                     lam_min_F_inv=0.05, W_norm=4, eps_N=5, gamma=4.0)
    assert generalised["lam"] == pytest.approx(6 / 20)
    assert generalised["delta"] == pytest.approx(0.8 + 4 * 25 / 8 + 0.15)


def test_theorem1_does_not_apply_when_lam_min_Q_is_at_most_gamma():
    n = theorem1_numbers(lam_min_Q=1.0, lam_max_P=20, lam_min_P=0.5, PB_norm=2, c0=3,
                           kappa=0.1, nu=0.05, lam_max_F_inv=0.05, lam_min_F_inv=0.05,
                           W_norm=4, eps_N=5)
    assert not n["applies"]
    assert "λ_min(Q)" in n["reason"] and "no decay" in n["reason"]


def test_theorem2_numbers():
    Delta = np.array([1.0, 2.0, 3.0, 0.0, 4.0])
    n = theorem2_numbers(lam_min_Q=10, lam_max_P=20, lam_min_P=0.5, kappa1=0.1,
                           kappa2=0.1, nu=0.05, lam_max_F_inv=0.05, lam_min_F_inv=0.05,
                           lam_max_Gamma_inv=0.2, lam_min_Gamma_inv=0.2, W_norm=0.0,
                           Delta=Delta)
    assert n["lam"] == pytest.approx(min(10 / 20, 0.1 / 0.05, 0.1 / 0.2))
    assert n["delta"] == pytest.approx(0.5 * 0.1 * 30 + 0.05)


def test_certificate_constants_are_outward_rounded_and_proved(paper_scenario, design, samples):
    fit = fit_ideal_weights(samples, kappa=design.kappa, rho=_PB_squared(design))
    cert = theorem1_certificate(design=design, Q=paper_scenario.matrix("theorem1.Q"),
                                  fit=fit, gamma=1.0, label="paper")
    L = lyapunov_design(paper_scenario)
    assert cert.lam_min_Q < L.lam_min_Q and cert.lam_min_P < L.lam_min_P
    assert cert.lam_max_P > L.lam_max_P and cert.PB_norm >= L.PB_norm
    assert Fraction(cert.PB_norm) ** 2 >= sum(Fraction(float(v)) ** 2 for v in
                                              (design.P[:, 2:4]).ravel())
    assert cert.lam_max_F_inv >= 1 / 20 and cert.lam_min_F_inv <= 1 / 20
    assert cert.applies and cert.eps_N == fit.eps_N
    assert set(cert.constants()) >= {"lam_min_Q", "lam_max_P", "lam_min_P", "PB_norm", "c0",
                                     "m", "kappa", "lam_max_F_inv", "lam", "delta",
                                     "x_bound", "W_tilde_bound", "W_norm", "eps_N"}


# --------------------------------------------------------------------------- tightening
def test_optimised_gamma_beats_the_paper_and_its_neighbours(design, samples):
    PB2 = _PB_squared(design)
    front = pareto_front(samples, kappa=design.kappa, rhos=PB2 * np.logspace(-1, 2, 6))
    kw = {"lam_min_Q": 10.0, "lam_max_P": float(np.linalg.eigvalsh(design.P)[-1]),
          "lam_min_P": float(np.linalg.eigvalsh(design.P)[0]), "PB_norm": math.sqrt(PB2),
          "kappa": design.kappa, "nu": design.nu, "c0": design.c0,
          "lam_max_F_inv": 1 / 20}
    gamma, _ = optimise_gamma(front, **kw)
    best = _thm1_bound_front(front, gamma=gamma, **kw)[0]
    for other in (1.0, 0.9 * gamma, 1.1 * gamma):
        assert best <= _thm1_bound_front(front, gamma=other, **kw)[0]


def test_optimised_Q_keeps_PB_and_tightens(paper_scenario, design, samples):
    PB2 = _PB_squared(design)
    front = pareto_front(samples, kappa=design.kappa, rhos=PB2 * np.logspace(-1, 2, 4))
    opt = optimise_Q(paper_scenario, design, theorem=Theorem.THM1, front=front)
    assert opt["bound"] < opt["paper_bound"]
    assert np.linalg.norm(opt["P"][:, 2:4]) == pytest.approx(math.sqrt(PB2), rel=1e-9)
    assert np.linalg.eigvalsh(opt["Q"])[0] > opt["gamma"] > 0
    A = lyapunov_design(paper_scenario).A
    residual = A.T @ opt["P"] + opt["P"] @ A + opt["Q"]
    assert np.linalg.norm(residual) <= 1e-12 * np.linalg.norm(opt["Q"])


# --------------------------------------------------------------------------- closure
def test_closure_extent_is_exact_at_the_boundary():
    P = np.eye(4)
    inside = closure_extent(P=P, level=Fraction(1, 2), x_box=np.ones(4))
    assert inside["inside"] and inside["extent"] == [1.0] * 4
    outside = closure_extent(P=P, level=Fraction(1, 2) + Fraction(1, 10**30),
                               x_box=np.ones(4))
    assert not outside["inside"]


def test_exact_level_matches_float(design):
    x0 = np.array([0.3, -0.2, 0.1, 0.2])
    W = np.full((9, 2), 0.5)
    V0, ratio = exact_level(x0=x0, P=design.P, W_tilde0=W, F=design.F, delta=2.0, lam=0.5)
    expected = 0.5 * x0 @ design.P @ x0 + 0.5 * np.trace(W.T @ np.linalg.solve(design.F, W))
    assert float(V0) == pytest.approx(expected, rel=NUMERIC_RTOL)
    assert ratio == 4


# --------------------------------------------------------------------------- local search
def test_search_finds_what_sampling_misses_and_the_fit_covers_it(paper_scenario, design,
                                                                 samples):
    """On the default S the η of the samples alone is broken between them; the search finds
    such points, and the searched fit holds at every sample, the found ones included."""
    plain = fit_eta(samples)
    t, x, p = search_worst(samples, paper_scenario, design, eta=plain.eta)
    found = join_runs(samples, paper_scenario, design,
                        tuple((t[i:i + 1], x[:, i:i + 1], p[:, i]) for i in range(t.size)),
                        source="search")
    assert found.counts()["search"] == t.size == SEARCH_STARTS * len(NESTED_SCALES)
    assert cover_samples(plain, found).eta[0] > plain.eta[0]      # sampling alone missed it
    fit, searched, log = fit_with_search(samples, paper_scenario, design,
                                           lambda s, previous: fit_eta(s))
    norm_f = np.sqrt(np.sum(searched.f**2, axis=1))
    r = np.linalg.norm(searched.x, axis=0)
    assert np.all(norm_f <= (fit.eta[0] + fit.eta[1] * r + fit.eta[2] * r**2)[None])
    assert log["points_added"] == searched.counts()["search"] > 0


def test_cover_raises_eps_to_every_sample(design, samples):
    subset = dataclasses.replace(samples, t=samples.t[:1000], x=samples.x[:, :1000],
                                 p=samples.p[:, :1000], source=samples.source[:1000],
                                 phi=samples.phi[:, :1000], f=samples.f[:, :, :1000])
    fit = fit_ideal_weights(subset, kappa=design.kappa, rho=_PB_squared(design))
    covered = cover_samples(fit, samples)
    assert np.array_equal(covered.W, fit.W)
    assert covered.eps_N == samples.residuals(fit.W).max() >= fit.eps_N
    assert covered.dual == fit.dual and covered.gap >= fit.gap


# --------------------------------------------------------------------------- selection
def _with_ties(rng, n: int, kind: str) -> np.ndarray:
    v = rng.normal(size=n)
    if kind == "ties":
        v = np.round(v, 1)                               # many equal values
    elif kind == "nan":
        v[rng.integers(0, n, size=max(1, n // 10))] = np.nan
    elif kind == "signed_zero":
        v = np.where(rng.random(n) < 0.5, 0.0, -0.0) * np.round(v, 0)
    return v


@pytest.mark.fast
@pytest.mark.parametrize("kind", ["distinct", "ties", "nan", "signed_zero"])
def test_partial_selection_selects_what_the_sort_selects(kind):
    """The working sets and search starts are chosen by a linear-time selection: the set of
    the k largest (and, for distinct values, the order of the m largest) must be the one
    np.argsort selects, ties and NaN included, so that no fit changes."""
    rng = np.random.default_rng(7)
    for n in (1, 2, 17, 300, 5000):
        v = _with_ties(rng, n, kind)
        for k in sorted({0, 1, 2, n // 3, n - 1, n, n + 2}):
            assert np.array_equal(_largest(v, k), np.sort(np.argsort(-v)[:k])), (n, k)
            lead = _leading(v, k)
            ref = np.argsort(-v)[:k]
            # where values tie the sort's own order of them decides (the fallback is the sort)
            assert np.array_equal(v[lead], v[ref], equal_nan=True), (n, k)
            if kind in ("distinct", "nan"):
                assert np.array_equal(lead, ref), (n, k)


@pytest.mark.fast
def test_partial_selection_falls_back_on_a_tie_at_the_cut(monkeypatch):
    """A tie across the cut is left to the sort (which of the tied entries it keeps is its
    own choice); a selection that ignored the tie would pick another entry."""
    v = np.array([5.0, 1.0, 3.0, 3.0, 0.0])
    calls = []
    real = np.argsort
    monkeypatch.setattr(np, "argsort", lambda a, *args, **kw: calls.append(a.size)
                        or real(a, *args, **kw))
    assert np.array_equal(_largest(v, 2), np.sort(real(-v)[:2]))
    assert calls == [5]                                   # the full sort decided
    calls.clear()
    assert np.array_equal(_largest(v, 3), [0, 2, 3])    # no tie at the cut: no full sort
    assert calls == []
