"""Tests of flnn_sym/design/error_system.py: every check of the stage passes on the default
scenario,
and each one fails on a deliberately wrong input (a wrong f, B, P, A, law or model)."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from tolerances import NUMERIC_RTOL

from flnn_sym.derivation import error_system_document as esd
from flnn_sym.design import error_system as es
from flnn_sym.design.lyapunov_design import lyapunov_design, solve_lyapunov
from flnn_sym.model import paper as dynamics
from flnn_sym.scenario import Gains, state_matrices

STAGE_CHECKS = {
    "error_system.eq3", "error_system.eq5", "error_system.f_ocr_erratum", "error_system.eq9",
    "error_system.P_closed_form", "error_system.P_closed_form_positive_definite",
    "error_system.state_matrices_numeric", "error_system.A_charpoly", "error_system.A_hurwitz",
    "error_system.P_residual", "error_system.P_scipy", "error_system.P_exact",
    "error_system.P_exact_positive_definite", "error_system.P_closed_form_numeric",
    "error_system.invariants_closed_form_numeric", "error_system.eq5_model_sampled",
    "error_system.eq9_model_sampled",
}


def failed_ids(checks) -> set[str]:
    return {c.id for c in checks if not c.passed}


@pytest.fixture(scope="module")
def symbols():
    return es.error_symbols(9)


@pytest.fixture(scope="module")
def paper_stage(paper_scenario):
    return esd.error_system_stage(paper_scenario)


@pytest.fixture(scope="module")
def paper_design(paper_scenario):
    return lyapunov_design(paper_scenario)


# --------------------------------------------------------------------------- the stage
def test_every_stage_check_passes(paper_stage):
    ids = [c.id for c in paper_stage.checks]
    assert set(ids) == STAGE_CHECKS
    assert len(ids) == len(set(ids))
    failed = [f"{c.id}: {c.detail}" for c in paper_stage.checks if not c.passed]
    assert not failed, "\n".join(failed)
    assert paper_stage.name == "error_system"


def test_document_cites_equations_and_ends_with_the_table(paper_stage):
    md = paper_stage.markdown
    for tag in ("(3)", "(5)", "(9)", "Erratum"):
        assert tag in md
    assert md.rstrip().endswith(paper_stage.checks[-1].detail.replace("|", "\\|") + " |")


def test_stage_is_deterministic(paper_scenario, paper_stage):
    again = esd.error_system_stage(paper_scenario)
    assert again.markdown == paper_stage.markdown
    assert again.checks == paper_stage.checks


# --------------------------------------------------------------------------- (3), (5), erratum
def test_eq3_fails_for_a_law_without_the_disturbance(symbols, monkeypatch):
    assert es.check_computed_torque(symbols).passed
    monkeypatch.setattr(es, "perfect_torque", lambda s: s.M * es.zeta(s) + s.H)
    check = es.check_computed_torque(symbols)
    assert check.id == "error_system.eq3" and not check.passed


def test_eq5_fails_for_sign_flipped_f(symbols):
    f = es.model_error(symbols)
    assert es.check_error_system(symbols, f).passed
    check = es.check_error_system(symbols, -f)
    assert check.id == "error_system.eq5" and not check.passed


def test_eq5_fails_for_the_ocr_reading(symbols):
    check = es.check_error_system(symbols, es.model_error_ocr(symbols))
    assert check.id == "error_system.eq5" and not check.passed


def test_erratum_check_fails_when_the_readings_are_claimed_equal(symbols):
    f = es.model_error(symbols)
    assert es.check_model_error_erratum(symbols, f, es.model_error_ocr(symbols)).passed
    check = es.check_model_error_erratum(symbols, f, f)
    assert check.id == "error_system.f_ocr_erratum" and not check.passed


# --------------------------------------------------------------------------- (9)
def test_eq9_fails_for_a_wrong_B(symbols):
    A, B = es.symbolic_state_matrices(symbols.kp, symbols.kv)
    assert es.check_state_space(symbols, A, B).passed
    check = es.check_state_space(symbols, A, -B)
    assert check.id == "error_system.eq9" and not check.passed
    swapped = sp.Matrix.vstack(sp.eye(2), sp.zeros(2, 2))
    assert not es.check_state_space(symbols, A, swapped).passed


def test_eq9_fails_for_a_wrong_A(symbols):
    A, B = es.symbolic_state_matrices(symbols.kp, symbols.kv)
    wrong = A.subs(symbols.kv, -symbols.kv)
    assert not es.check_state_space(symbols, wrong, B).passed


def test_eq9_fails_for_sign_flipped_f(symbols):
    A, B = es.symbolic_state_matrices(symbols.kp, symbols.kv)
    check = es.check_state_space(symbols, A, B, -es.model_error(symbols))
    assert check.id == "error_system.eq9" and not check.passed


# --------------------------------------------------------------------------- closed-form P
@pytest.fixture(scope="module")
def closed_form(symbols):
    A, _ = es.symbolic_state_matrices(symbols.kp, symbols.kv)
    q = sp.Symbol("q", positive=True)
    return A, q, es.lyapunov_closed_form(symbols.kp, symbols.kv, q)


def test_closed_form_P_passes(closed_form):
    A, q, P = closed_form
    checks = es.check_lyapunov_closed_form(A, P, q)
    assert [c.id for c in checks] == ["error_system.P_closed_form",
                                      "error_system.P_closed_form_positive_definite"]
    assert all(c.passed for c in checks)


def test_closed_form_fails_for_P_of_another_Q(closed_form, symbols):
    A, q, _ = closed_form
    P_other = es.lyapunov_closed_form(symbols.kp, symbols.kv, 2 * q)
    assert failed_ids(es.check_lyapunov_closed_form(A, P_other, q)) == \
        {"error_system.P_closed_form"}


def test_closed_form_positive_definiteness_fails_for_minus_P(closed_form):
    A, q, P = closed_form
    assert "error_system.P_closed_form_positive_definite" in \
        failed_ids(es.check_lyapunov_closed_form(A, -P, q))


def test_closed_form_invariants_match_numpy(closed_form, symbols, rng):
    _, q, P = closed_form
    invariants = es.closed_form_invariants(P)
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    for kp, kv, qv in rng.uniform(0.5, 20.0, (20, 3)):
        values = {symbols.kp: kp, symbols.kv: kv, q: qv}
        P_num = np.array(P.subs(values).evalf().tolist(), dtype=float)
        eig = np.linalg.eigvalsh(P_num)
        got = {k: float(v.subs(values).evalf()) for k, v in invariants.items()}
        assert got["lam_min_P"] == pytest.approx(eig[0], rel=NUMERIC_RTOL)
        assert got["lam_max_P"] == pytest.approx(eig[-1], rel=NUMERIC_RTOL)
        assert got["PB_norm"] == pytest.approx(np.linalg.norm(P_num @ B), rel=NUMERIC_RTOL)


# --------------------------------------------------------------------------- numeric P
def test_numeric_P_passes(paper_design):
    checks = es.check_lyapunov_solution(paper_design.A, paper_design.Q, paper_design.P)
    assert {c.id for c in checks} == {
        "error_system.P_residual", "error_system.P_scipy", "error_system.P_exact",
        "error_system.P_exact_positive_definite", "error_system.P_closed_form_numeric"}
    assert all(c.passed for c in checks)


def test_numeric_P_of_another_Q_fails(paper_design):
    P_other = solve_lyapunov(paper_design.A, 2.0 * paper_design.Q)
    failed = failed_ids(es.check_lyapunov_solution(paper_design.A, paper_design.Q, P_other))
    assert failed == {"error_system.P_residual", "error_system.P_scipy", "error_system.P_exact",
                      "error_system.P_closed_form_numeric"}


def test_numeric_P_slightly_wrong_fails(paper_design):
    P_bad = paper_design.P.copy()
    P_bad[0, 0] *= 1 + 1e-9
    failed = failed_ids(es.check_lyapunov_solution(paper_design.A, paper_design.Q, P_bad))
    assert "error_system.P_residual" in failed and "error_system.P_exact" in failed


def test_exact_P_positive_definiteness_fails_for_negative_Q(paper_design):
    Q = -paper_design.Q
    P = -paper_design.P  # solves AᵀP + PA = −Q for this Q, and is negative definite
    assert "error_system.P_exact_positive_definite" in \
        failed_ids(es.check_lyapunov_solution(paper_design.A, Q, P))


def test_exact_solution_is_independent_of_scipy(paper_design):
    P_exact = es.exact_lyapunov_solution(paper_design.A, paper_design.Q)
    A = sp.Matrix(paper_design.A.tolist()).applyfunc(sp.nsimplify)
    assert (A.T * P_exact + P_exact * A + sp.Matrix(paper_design.Q.tolist()).applyfunc(
        sp.nsimplify)) == sp.zeros(4, 4)


# --------------------------------------------------------------------------- Hurwitz
def test_hurwitz_passes_and_fails_for_negative_kv(symbols, paper_design, paper_scenario):
    A_sym, _ = es.symbolic_state_matrices(symbols.kp, symbols.kv)
    kp, kv = paper_scenario.gains.kp, paper_scenario.gains.kv
    assert all(c.passed for c in es.check_hurwitz(A_sym, (symbols.kp, symbols.kv),
                                                  paper_design, kp, kv))
    A_bad, _ = state_matrices(Gains(kp=kp, kv=-kv))
    design_bad = dataclasses.replace(paper_design, A=A_bad, eig_A=np.linalg.eigvals(A_bad))
    checks = es.check_hurwitz(A_sym, (symbols.kp, symbols.kv), design_bad, kp, -kv)
    assert failed_ids(checks) == {"error_system.A_hurwitz"}


def test_charpoly_fails_for_a_wrong_A(symbols, paper_design, paper_scenario):
    A_sym, _ = es.symbolic_state_matrices(symbols.kp, symbols.kv)
    wrong = A_sym.subs(symbols.kp, -symbols.kp)
    checks = es.check_hurwitz(wrong, (symbols.kp, symbols.kv), paper_design,
                              paper_scenario.gains.kp, paper_scenario.gains.kv)
    assert "error_system.A_charpoly" in failed_ids(checks)


def test_state_space_symbolic_matches_numeric(paper_scenario, symbols):
    A_sym, B_sym = es.symbolic_state_matrices(symbols.kp, symbols.kv)
    A, B = state_matrices(paper_scenario.gains)
    values = {symbols.kp: paper_scenario.gains.kp, symbols.kv: paper_scenario.gains.kv}
    assert np.array_equal(np.array(A_sym.subs(values).tolist(), dtype=float), A)
    assert np.array_equal(np.array(B_sym.tolist(), dtype=float), B)


# --------------------------------------------------------------------------- sampled model checks
def _model_check_arguments(scenario):
    A, B = state_matrices(scenario.gains)
    return dict(p_true=scenario.robot_true.vector(), p_nominal=scenario.robot_nominal.vector(),
                kp=scenario.gains.kp, kv=scenario.gains.kv, A=A, B=B)


def test_model_checks_pass(paper_scenario):
    checks = es.check_error_system_model(**_model_check_arguments(paper_scenario))
    assert [c.id for c in checks] == ["error_system.eq5_model_sampled",
                                      "error_system.eq9_model_sampled"]
    assert all(c.passed for c in checks)
    assert all(c.method == "sampled" and "1000 seeded samples" in c.detail for c in checks)


def test_eq9_model_check_fails_for_a_wrong_B(paper_scenario):
    arguments = _model_check_arguments(paper_scenario)
    arguments["B"] = -arguments["B"]
    assert failed_ids(es.check_error_system_model(**arguments)) == \
        {"error_system.eq9_model_sampled"}


def test_eq9_model_check_fails_for_a_wrong_A(paper_scenario):
    arguments = _model_check_arguments(paper_scenario)
    arguments["A"] = state_matrices(Gains(kp=paper_scenario.gains.kp,
                                             kv=paper_scenario.gains.kv + 1.0))[0]
    assert "error_system.eq9_model_sampled" in failed_ids(
        es.check_error_system_model(**arguments))


def test_eq5_model_check_fails_for_a_wrong_plant(paper_scenario, monkeypatch):
    """The plant's disturbance enters with the wrong sign: (5) no longer holds."""
    fns = dynamics.model_functions()
    q, dq, tau, tau_d = (ca.SX.sym(n, 2) for n in ("q", "dq", "tau", "tau_d"))
    p = ca.SX.sym("p", fns.M.size1_in(1))
    wrong = ca.Function("wrong_forward", [q, dq, tau, tau_d, p],
                        [fns.forward(q, dq, tau, -tau_d, p)])
    monkeypatch.setattr(dynamics, "model_functions",
                        lambda: dataclasses.replace(fns, forward=wrong))
    failed = failed_ids(es.check_error_system_model(**_model_check_arguments(paper_scenario)))
    assert "error_system.eq5_model_sampled" in failed


# ------------------------------------------------------------------ stage-level inline checks
def test_stage_flags_numeric_matrices_that_differ(paper_scenario, monkeypatch):
    real = state_matrices

    def wrong(gains):
        A, B = real(gains)
        return A, -B

    monkeypatch.setattr(esd, "state_matrices", wrong)
    assert "error_system.state_matrices_numeric" in \
        failed_ids(esd.error_system_stage(paper_scenario).checks)


def test_stage_flags_invariants_that_disagree_with_the_closed_form(paper_scenario, monkeypatch):
    design = lyapunov_design(paper_scenario)
    wrong = dataclasses.replace(design, lam_min_P=design.lam_min_P * (1 + 1e-6))
    monkeypatch.setattr(esd, "lyapunov_design", lambda scenario, Q=None: wrong)
    assert "error_system.invariants_closed_form_numeric" in \
        failed_ids(esd.error_system_stage(paper_scenario).checks)
