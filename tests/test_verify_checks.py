"""Tests of flnn_sym/verify/checks/*.py and registry.py: each numbered check catches a wrong
claim, the registry drives run_checks, and the symbolic lemmas gate the proofs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from verify_helpers import pieces, run_checks

from flnn_sym import verify as V
from flnn_sym.verify import lemmas as lemmas_module


@pytest.fixture(scope="module")
def base(paper_scenario, paper_bounds):
    """Design, S, the paper certificates, the loops and default runs."""
    return pieces(paper_scenario)


def _shifted(cert, **changes):
    return dataclasses.replace(cert, **changes)


# --------------------------------------------------------------------------- the registry
@pytest.mark.fast
def test_the_registry_orders_the_titles():
    numbers = [check.number for check in V.REGISTRY]
    assert numbers == [1, 2, 3, 4, 5, 6]
    assert list(V.CHECK_TITLES) == [cid for check in V.REGISTRY for cid, _, _ in check.titles]
    assert [n for n, _, _ in V.CHECK_TITLES.values()] == sorted(
        n for n, _, _ in V.CHECK_TITLES.values())
    assert V.CHECK_TITLES["closure"] == (6, "{V <= max(V(0), δ/λ)} projected on x lies "
                                            "inside S", "(20)")


def test_the_registry_drives_run_checks(paper_scenario, base):
    """A check added to a copy of the registry runs and reports, after the others."""
    seen = []

    def extra(ctx):
        seen.append(ctx.run.t.size)
        return V.Outcome({"extra.V_positive": V.CheckResult(
            "extra.V_positive", V.SAMPLED if np.all(ctx.values["V"] > 0) else V.VIOLATED,
            "V > 0 at the samples", samples=int(ctx.run.t.size))})

    added = V.NumberedCheck(number=7, titles=(("extra.V_positive", "V > 0", "(13)"),), run=extra)
    checks, _ = run_checks(paper_scenario, base, "thm1", registry=(*V.REGISTRY, added))
    assert list(checks)[-1] == "extra.V_positive"
    assert checks["extra.V_positive"].status == V.SAMPLED
    assert seen == [base["thm1"]["run"].t.size]
    without, _ = run_checks(paper_scenario, base, "thm1",
                            registry=tuple(c for c in V.REGISTRY if c.number != 3))
    assert "comparison_20" not in without and "vdot_fd" in without


# --------------------------------------------------------------------------- each check
def test_check1_catches_a_Vdot_from_another_closed_loop(paper_scenario, base):
    """V̇ from the flipped weight law along a run of the sound loop is not dV/dt."""
    sc = paper_scenario
    wrong = V.closed_loop("thm1", sc.flnn, sc.trajectory, flip_weight_sign=True)
    checks, _ = run_checks(sc, base, "thm1", fn=wrong)
    assert checks["vdot_fd"].status == V.VIOLATED
    assert "re_evaluated" in checks["vdot_fd"].worst


def test_check1_refines_an_under_resolved_transient(paper_scenario, base):
    """Monte Carlo run 69 (seed 0) starts with a transient faster than the 10 ms grid."""
    sc = paper_scenario
    spec = V.draw_runs(sc, 70, 0)[69]
    fn = base["thm1"]["fn"]
    run = V.integrate(fn=fn, scenario=sc, design=base["design"], spec=spec)
    cert = base["cert"]["thm1"]
    static = V.static_checks(cert, scenario=sc, design=base["design"],
                             samples=base["samples"])
    chain = V.chain_function(fn, cert, base["design"], rtol=sc.simulation.rtol,
                             atol=sc.simulation.atol)
    coarse, _ = V.run_checks(cert, run=run, chain=chain, scenario=sc, static=static,
                             neurons=9, controller="thm1")
    assert {c.id: c for c in coarse}["vdot_fd"].status == V.VIOLATED
    fine, _ = run_checks(sc, base, "thm1", run=run)
    assert fine["vdot_fd"].status == V.SAMPLED
    assert fine["vdot_fd"].worst["refined"][0]["h"] == sc.simulation.dt / V.FD_REFINE


@pytest.mark.parametrize("controller, changes, cid", [
    ("thm1", {"lam_min_Q": 10.5}, "chain.16_17"),            # λ_min(Q) claimed too large
    ("thm2", {"lam_min_Q": 10.5}, "chain.16_17"),
    ("thm2", {"lam": 0.6}, "chain.17_19"),                   # λ₂ claimed too large
    ("thm1", {"delta": 1e-3, "lam": 5.0}, "comparison_20"),   # (20) far too tight
    ("thm1", {"lam_min_P": 1e6}, "ultimate_bound"),           # envelope far too tight
    ("thm2", {"lam_min_P": 1e6}, "ultimate_bound"),
    ("thm1", {"c0": 1.0}, "assumption.c0"),                   # c₀ below ‖I − M⁻¹‖_F
    ("thm1", {"m": 1.0}, "assumption.m"),                     # m above λ_min(M⁻¹)
])
def test_each_check_catches_a_wrong_claim(paper_scenario, base, controller, changes, cid):
    cert = _shifted(base["cert"][controller], **changes)
    checks, _ = run_checks(paper_scenario, base, controller, certificate=cert)
    assert checks[cid].status == V.VIOLATED, checks[cid]


def test_eps_N_below_the_run_is_caught_along_the_run(paper_scenario, base):
    checks, _ = run_checks(paper_scenario, base, "thm1")
    along = checks["assumption.eps_N"].worst["lhs"]
    cert = _shifted(base["cert"]["thm1"], eps_N=0.9 * along)
    checks, _ = run_checks(paper_scenario, base, "thm1", certificate=cert)
    assert checks["assumption.eps_N"].status == V.VIOLATED
    assert "along the run: violated" in checks["assumption.eps_N"].detail


def test_negative_Delta_hat_Psi_is_caught(paper_scenario, base):
    run = base["thm2"]["run"]
    s = run.s.copy()
    s[-5:, 100:] *= -1                          # a doctored trajectory with Δ̂ < 0
    doctored = dataclasses.replace(run, s=s)
    checks, _ = run_checks(paper_scenario, base, "thm2", run=doctored)
    assert checks["assumption.Delta_hat_Psi"].status == V.VIOLATED


def test_a_run_leaving_the_x_box_is_caught(paper_scenario, base):
    spec = dataclasses.replace(V.default_spec(paper_scenario), e0=np.array([0.49, 0.0]),
                               de0=np.array([1.49, 1.49]))
    run = V.integrate(fn=base["thm1"]["fn"], scenario=paper_scenario, design=base["design"],
                      spec=spec)
    checks, _ = run_checks(paper_scenario, base, "thm1", run=run)
    assert checks["assumption.in_S"].status == V.VIOLATED
    assert "leaves the x-box" in checks["assumption.in_S"].detail


def test_closure_can_be_proved(paper_scenario, base):
    """With W = 0, a tiny δ and a small x(0) the promised region is a small ellipsoid."""
    cert = _shifted(base["cert"]["thm1"], W=np.zeros((9, 2)), delta=1e-6)
    spec = dataclasses.replace(V.default_spec(paper_scenario), e0=np.array([0.01, 0.0]),
                               de0=np.zeros(2))
    run = V.integrate(fn=base["thm1"]["fn"], scenario=paper_scenario, design=base["design"],
                      spec=spec)
    checks, numbers = run_checks(paper_scenario, base, "thm1", certificate=cert, run=run)
    assert checks["closure"].status == V.PROVED
    assert numbers.closure["inside"]
    assert numbers.as_dict()["closure"] == numbers.closure and "series" not in numbers.as_dict()


def test_a_failing_symbolic_lemma_breaks_the_proof(paper_scenario, base, monkeypatch):
    """The links proved by flnn_sym.derivation.lyapunov's lemmas fail when a lemma does (here a
    lemma
    checked with the dropped '− 1', which lyapunov reports as failing)."""
    from flnn_sym.derivation import lyapunov

    broken = {c.id: c for c in lyapunov.check_theorem1(drop_minus_one=True)}
    assert not broken["lyapunov.eq17_to_eq19"].passed
    monkeypatch.setattr(lemmas_module, "lemma_results", lambda theorem: broken)
    static = V.static_checks(base["cert"]["thm1"], scenario=paper_scenario,
                             design=base["design"], samples=base["samples"])
    assert static["chain.17_19"].status == V.VIOLATED
    assert "lyapunov.eq17_to_eq19" in static["chain.17_19"].detail
    assert static["chain.16_17"].status == V.PROVED


@pytest.mark.fast
def test_the_titles_table_is_the_registrys():
    """The table the verdicts read (flnn_sym.verify.titles) lists exactly the ids, numbers,
    statements and equations of the registry's checks, and a changed title is seen."""
    from flnn_sym.verify.registry import REGISTRY, check_titles
    from flnn_sym.verify.titles import CHECK_TITLES

    assert check_titles(REGISTRY) == CHECK_TITLES
    first = REGISTRY[0]
    changed = dataclasses.replace(first, titles=((first.titles[0][0], "another", "(13)"),))
    assert check_titles((changed, *REGISTRY[1:])) != CHECK_TITLES
