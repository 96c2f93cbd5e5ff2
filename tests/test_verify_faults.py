"""Tests of flnn_sym/verify/faults.py: every broken design is rejected naming the right
check, and conservative changes are not faults."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from verify_helpers import checks_by_id, pieces, run_checks

from flnn_sym import verify as V
from flnn_sym.certify.certificates import theorem1_certificate, theorem1_numbers
from flnn_sym.certify.fits import fit_ideal_weights
from flnn_sym.design.controller import controller_design


@pytest.fixture(scope="module")
def base(paper_scenario, paper_bounds):
    """Design, S, the paper certificates, the loops and default runs."""
    return pieces(paper_scenario)


BROKEN = [
    ("thm1", "weight_sign", "chain.15_16"), ("thm1", "P_other_Q", "chain.eq15"),
    ("thm1", "m_nominal", "assumption.m"), ("thm1", "eps_underestimated", "assumption.eps_N"),
    ("thm1", "lambda_no_minus_one", "chain.17_19"), ("thm1", "disturbance", "assumption.in_S"),
    ("thm2", "weight_sign", "chain.15_16"), ("thm2", "P_other_Q", "chain.eq15"),
    ("thm2", "m_nominal", "assumption.m"), ("thm2", "eps_underestimated", "assumption.eta"),
    ("thm2", "disturbance", "assumption.in_S")]


@pytest.mark.fast
def test_every_fault_is_tested_with_its_expected_check():
    thm1 = {fault: expected for controller, fault, expected in BROKEN if controller == "thm1"}
    assert thm1 == V.EXPECTED and set(thm1) == set(V.FAULTS)


@pytest.mark.parametrize("controller, fault, expected", BROKEN)
def test_broken_design_is_rejected_naming_the_check(paper_scenario, paper_bounds, controller,
                                                    fault, expected):
    rep = V.verify(scenario=paper_scenario, controllers=(controller,), tighten=False,
                   fault=fault, log=lambda *_: None)
    assert rep.exit_code == 1
    # Theorem 2's fault goes into the certificate of the simulated arm (the one for every arm
    # of the box has slack for this arm, which may hide a halved η)
    label = "simulated arm" if controller == "thm2" else "paper"
    checks = checks_by_id(rep.data["controllers"][controller]["certificates"][label])
    assert checks[expected]["status"] == V.VIOLATED, checks[expected]
    worst = checks[expected]["worst"]
    if "re_evaluated" in worst and worst["re_evaluated"].get("rhs") is not None:
        # the counterexample, re-evaluated at that point alone, still breaks the inequality
        again = worst["re_evaluated"]
        assert again["lhs"] == pytest.approx(worst["lhs"], rel=1e-9)
        assert again["rhs"] == pytest.approx(worst["rhs"], rel=1e-9)
    assert rep.data["fault"] == fault and rep.data["fault_description"] == V.FAULTS[fault]


def test_weight_sign_fault_names_the_cancellation_step(paper_scenario, base):
    sc = paper_scenario
    fn = V.closed_loop("thm1", sc.flnn, sc.trajectory, flip_weight_sign=True)
    run = V.integrate(fn=fn, scenario=sc, design=base["design"], spec=V.default_spec(sc))
    checks, _ = run_checks(sc, base, "thm1", run=run, fn=fn)
    c = checks["chain.15_16"]
    assert c.status == V.VIOLATED
    assert "weight law (12) cancels" in c.detail and "t = " in c.detail and "x = " in c.detail
    # the flipped loop is still consistent data: V̇ is the derivative of its own V
    assert checks["vdot_fd"].status == V.SAMPLED
    assert checks["chain.eq15"].status == V.SAMPLED


def test_conservative_changes_are_not_faults(paper_scenario, base):
    """A larger ε_N, a smaller m, a larger c₀ or a smaller disturbance only loosen the bound."""
    sc = paper_scenario
    cert = base["cert"]["thm1"]
    looser = dataclasses.replace(cert, eps_N=2 * cert.eps_N)
    numbers = theorem1_numbers(**{k: getattr(cert, k) for k in (
        "lam_min_Q", "lam_max_P", "lam_min_P", "PB_norm", "c0", "kappa", "nu",
        "lam_max_F_inv", "lam_min_F_inv")}, W_norm=cert.W_norm, eps_N=looser.eps_N)
    looser = dataclasses.replace(looser, delta=numbers["delta"], x_bound=numbers["x_bound"])
    checks, _ = run_checks(sc, base, "thm1", certificate=looser)
    assert all(c.status != V.VIOLATED for c in checks.values())
    design = controller_design(sc, m=base["design"].m / 2, c0=2 * base["design"].c0)
    fn = base["thm1"]["fn"]
    run = V.integrate(fn=fn, scenario=sc, design=design, spec=V.default_spec(sc))
    PB2 = float(np.linalg.norm(design.P[:, 2:4])) ** 2
    cert2 = theorem1_certificate(design=design, Q=sc.matrix("theorem1.Q"), gamma=1.0,
                                 label="paper", fit=fit_ideal_weights(
                                     base["samples"], kappa=design.kappa, rho=PB2))
    checks, _ = run_checks(sc, base, "thm1", certificate=cert2, run=run, design=design)
    assert all(c.status != V.VIOLATED for c in checks.values())
    spec = dataclasses.replace(V.default_spec(sc), d=np.array([0.5, 0.25]))
    run = V.integrate(fn=fn, scenario=sc, design=base["design"], spec=spec)
    checks, _ = run_checks(sc, base, "thm1", run=run)
    assert all(c.status != V.VIOLATED for c in checks.values())
