"""Tests of flnn_sym/derivation/lyapunov.py: every check passes, and each fails on a wrong input."""

import dataclasses

import numpy as np
import pytest
import sympy as sp
from tolerances import NUMERIC_RTOL

from flnn_sym.certify.certificates import theorem1_numbers, theorem2_numbers
from flnn_sym.derivation import lyapunov as L
from flnn_sym.derivation.lyapunov_document import lyapunov_stage


def _by_id(checks):
    return {c.id: c for c in checks}


@pytest.fixture(scope="module")
def theorem1():
    return _by_id(L.check_theorem1())


@pytest.fixture(scope="module")
def theorem2():
    return _by_id(L.check_theorem2())


def test_every_check_passes(theorem1, theorem2, paper_scenario):
    checks = list(theorem1.values()) + list(theorem2.values()) + \
        L.check_assumptions(paper_scenario)
    failed = [c.id for c in checks if not c.passed]
    assert not failed
    assert all(c.method == "symbolic" for c in checks)
    assert len(checks) >= 25


def test_stage_document(paper_scenario):
    result = lyapunov_stage(paper_scenario)
    assert result.passed and result.name == "lyapunov"
    for text in ("(15)", "(19)", "(20)", "Theorem 2", "A2", r"\lambda_2 =", "| `lyapunov.eq15`"):
        assert text in result.markdown, text


def test_flipped_weight_law_is_caught():
    checks = _by_id(L.check_theorem1(weight_sign=-1))
    assert not checks["lyapunov.weight_law"].passed
    assert not checks["lyapunov.weight_law_general_F"].passed


@pytest.mark.parametrize("term", ["trace", "eps", "robust"])
def test_dropped_term_in_eq15_is_caught(term):
    checks = _by_id(L.check_theorem1(drop=term))
    assert not checks["lyapunov.eq15"].passed
    assert not checks["lyapunov.eq15_general_F"].passed
    assert checks["lyapunov.weight_law"].passed


def test_wrong_robust_certificate_is_caught():
    checks = _by_id(L.check_theorem1(robust_slack_sign=-1))
    assert not checks["lyapunov.robust_term"].passed
    assert checks["lyapunov.young"].passed


def test_dropped_minus_one_in_lambda_is_caught():
    """λ = min{λ_min(Q)/λ_max(P), …} without the "− γ" does not follow from (17)."""
    checks = _by_id(L.check_theorem1(drop_minus_one=True))
    assert not checks["lyapunov.eq17_to_eq19"].passed
    assert checks["lyapunov.eq16_to_eq17"].passed


def test_theorem2_wrong_laws_are_caught():
    checks = _by_id(L.check_theorem2(delta_sign=-1))
    assert not checks["lyapunov.thm2_delta_law"].passed
    checks = _by_id(L.check_theorem2(drop_delta_law=True))
    assert not checks["lyapunov.thm2_chain"].passed


def test_theorem1_does_not_apply_for_small_Q(paper_scenario):
    t1 = dataclasses.replace(paper_scenario.theorem1,
                             Q=tuple(tuple(0.5 * v for v in row) for row in np.eye(4)))
    checks = _by_id(L.check_assumptions(dataclasses.replace(paper_scenario, theorem1=t1)))
    check = checks["lyapunov.theorem1_applies"]
    assert not check.passed and "NO bound" in check.detail and "0.5" in check.detail
    numbers = theorem1_numbers(lam_min_Q=0.5, lam_max_P=2.0, lam_min_P=0.1, PB_norm=1.0,
                               c0=1.0, kappa=0.1, nu=0.05, lam_max_F_inv=0.05,
                               lam_min_F_inv=0.05, W_norm=1.0, eps_N=1.0)
    assert numbers["applies"] is False and numbers["x_bound"] == float("inf")


def test_theorem2_needs_a_diagonal_gamma(paper_scenario):
    G = np.eye(5) * 5.0
    G[0, 1] = G[1, 0] = 1.0
    t2 = dataclasses.replace(paper_scenario.theorem2, Gamma=tuple(map(tuple, G)))
    checks = _by_id(L.check_assumptions(dataclasses.replace(paper_scenario, theorem2=t2)))
    assert not checks["lyapunov.theorem2_assumptions"].passed
    assert checks["lyapunov.theorem1_applies"].passed


def test_numeric_certificate_uses_the_proved_formulas(rng):
    """certificate.theorem{1,2}_numbers evaluate exactly the λ, δ derived here."""
    t1, t2 = L.theorem1_constants(), L.theorem2_constants()
    c = t1["symbols"]
    for _ in range(50):
        v = dict(lam_min_Q=rng.uniform(1.5, 20), lam_max_P=rng.uniform(1, 30),
                 lam_min_P=rng.uniform(0.1, 1), PB_norm=rng.uniform(0.5, 3),
                 c0=rng.uniform(1, 20), kappa=rng.uniform(0.01, 1), nu=rng.uniform(0.01, 1),
                 lam_max_F_inv=rng.uniform(0.01, 1), lam_min_F_inv=rng.uniform(0.001, 0.01),
                 W_norm=rng.uniform(0, 50), eps_N=rng.uniform(0, 50),
                 gamma=rng.uniform(0.1, 1.4))
        subs = {c["lambda_minQ"]: v["lam_min_Q"], c["lambda_maxP"]: v["lam_max_P"],
                c["lambda_minP"]: v["lam_min_P"], c["PB"]: v["PB_norm"], c["c_0"]: v["c0"],
                c["kappa"]: v["kappa"], c["nu"]: v["nu"],
                c["lambda_maxFinv"]: v["lam_max_F_inv"],
                c["lambda_minFinv"]: v["lam_min_F_inv"], c["W_norm"]: v["W_norm"],
                c["epsilon_N"]: v["eps_N"], c["gamma"]: v["gamma"]}
        got = theorem1_numbers(**v)
        for key in ("lam", "delta", "x_bound", "W_tilde_bound"):
            np.testing.assert_allclose(got[key], float(t1[key].subs(subs)), rtol=NUMERIC_RTOL)
        Delta = rng.uniform(0, 10, 5)
        w = dict(lam_min_Q=v["lam_min_Q"], lam_max_P=v["lam_max_P"],
                 lam_min_P=v["lam_min_P"], kappa1=v["kappa"], kappa2=rng.uniform(0.01, 1),
                 nu=v["nu"], lam_max_F_inv=v["lam_max_F_inv"],
                 lam_min_F_inv=v["lam_min_F_inv"], lam_max_Gamma_inv=rng.uniform(0.1, 1),
                 lam_min_Gamma_inv=rng.uniform(0.01, 0.1), W_norm=v["W_norm"], Delta=Delta)
        subs2 = {c["lambda_minQ"]: w["lam_min_Q"], c["lambda_maxP"]: w["lam_max_P"],
                 c["lambda_minP"]: w["lam_min_P"], c["kappa_1"]: w["kappa1"],
                 c["kappa_2"]: w["kappa2"], c["nu"]: w["nu"],
                 c["lambda_maxFinv"]: w["lam_max_F_inv"],
                 c["lambda_minFinv"]: w["lam_min_F_inv"],
                 c["lambda_maxGammainv"]: w["lam_max_Gamma_inv"],
                 c["lambda_minGammainv"]: w["lam_min_Gamma_inv"], c["W_norm"]: w["W_norm"],
                 c["Delta_norm"]: float(np.linalg.norm(Delta))}
        got2 = theorem2_numbers(**w)
        for key in ("lam", "delta", "x_bound", "W_tilde_bound", "Delta_tilde_bound"):
            np.testing.assert_allclose(got2[key], float(t2[key].subs(subs2)),
                                       rtol=NUMERIC_RTOL)


def test_v_bound_solves_the_comparison_ode():
    t1 = L.theorem1_constants()
    c = t1["symbols"]
    y = t1["V_bound"]
    lam, delta = t1["lam"], t1["delta"]
    assert sp.simplify(sp.diff(y, c["t"]) + lam * y - delta) == 0
    assert sp.simplify(y.subs(c["t"], 0) - c["V_0"]) == 0
