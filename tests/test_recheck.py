"""Tests of flnn_sym.certify.recheck: a certificate file re-checked from scratch (issue 11).

One real ``certificate.json`` is built once (the paper scenario's Theorem 1 certificate), then
tampered with: each tampering must be refuted with a counterexample, and a file whose ε_N is
still above every point must not be.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from certificate_helpers import complete_document
from certificate_helpers import read_fields as _read
from verify_helpers import default_report

from flnn_sym.certify import recheck as R
from flnn_sym.certify import recheck_file
from flnn_sym.certify.certificates import theorem1_numbers
from flnn_sym.certify.recheck_file import (
    CertificateFileError,
    _read_certificate,
    _read_set,
    read_certificate_file,
)
from flnn_sym.certify.recheck_items import (
    _definite_item,
    _derived_item,
    _inertia,
    _inertia_items,
    _matrix_items,
)
from flnn_sym.certify.recheck_proofs import prove_eps_N
from flnn_sym.certify.recheck_results import CertificateRecheck, RecheckItem, RecheckResult
from flnn_sym.certify.recheck_search import _design_constants
from flnn_sym.certify.samples import model_error_function
from flnn_sym.proof.tape import interval_function
from flnn_sym.scenario import PARAM_NAMES, scenario_to_toml
from flnn_sym.verify import certificate_document
from flnn_sym.verify.certificate_file import FORMAT
from flnn_sym.verify.verdict import INCONCLUSIVE, PROVED, SAMPLED, VIOLATED

AUDIT_POINT = {"t": 16.010, "e": (-0.5, -0.174), "de": (-1.5, -1.5),
               "arm": {"m1": 0.4, "m2": 3.45}, "d": (0.0, 1.0)}
"""The audit's counterexample to the paper certificate of Theorem 1 (issue 11)."""

AUDIT_RESIDUAL = 82.956
"""‖f − Wᵀφ‖ there, as the audit printed it (three decimals, so ± 0.0005)."""

AUDIT_SAMPLED_EPS = 82.1447
"""The sampled ε_N it exceeds, as the audit printed it."""

SEARCH = 256
"""Sobol points per scale in these tests (the corner grid of S is searched in full anyway)."""


def _one_certificate(scenario, theorem: str, name: str = "paper") -> dict:
    """The certificate file of the default verification (shared with tests/test_verify.py)
    with only the certificate ``name`` of ``theorem`` kept, through JSON as
    check-certificate reads it."""
    doc = json.loads(json.dumps(certificate_document(default_report(scenario), scenario)))
    doc["certificates"] = [c for c in doc["certificates"]
                           if c["theorem"] == theorem and c["name"] == name]
    return doc


@pytest.fixture(scope="module")
def document(paper_scenario):
    """The certificate file of the paper scenario's Theorem 1 paper certificate."""
    return _one_certificate(paper_scenario, "thm1")


@pytest.fixture(scope="module")
def inertia(document, paper_scenario, tmp_path_factory):
    """The re-derived c₀, m bounds (the real, uncached branch and bound, run once here)."""
    cache = tmp_path_factory.mktemp("cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("FLNN_SYM_CACHE_DIR", str(cache))
        bounds = _inertia(_read_set(document["certificates"][0], "", paper_scenario))
    assert list(cache.iterdir()) == []          # no disk cache was read or written
    return bounds


@pytest.fixture
def check(inertia, monkeypatch):
    """check_certificate with the module's re-derived inertia bounds (saves ~10 s a call)
    and the search only (the branch and bound that re-proves ε_N takes minutes on the full
    S; :func:`test_the_prover_proves_a_true_eps_and_refutes_a_false_one` runs it)."""
    monkeypatch.setattr(R, "_inertia", lambda S: inertia)

    def run(doc, **kw):
        return R.check_certificate(doc, search_points=SEARCH, **{"prove_seconds": 0, **kw})
    return run


@pytest.fixture(scope="module")
def untampered(document, inertia):
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(R, "_inertia", lambda S: inertia)
        return R.check_certificate(document, search_points=SEARCH, prove_seconds=0)


def _residual(doc: dict, point: dict, scenario) -> float:
    """‖f − Wᵀφ‖ at a point of S in floats (the CasADi model, not the search's function)."""
    cert = doc["certificates"][0]
    arm = np.array(cert["S"]["arm"]["lower"], dtype=float)
    for name, value in point["arm"].items():
        arm[PARAM_NAMES.index(name)] = value
    k = _design_constants(_read_certificate(cert, 0, scenario.flnn.neurons), scenario)
    fn = model_error_function(scenario.flnn, scenario.trajectory)
    f, phi = fn(point["t"], [*point["e"], *point["de"]], arm, point["d"], k)
    W = np.array(cert["W"])
    return float(np.linalg.norm(np.array(f).ravel() - W.T @ np.array(phi).ravel()))


def _with_eps(doc: dict, eps: float, W=None) -> dict:
    """``doc`` with ε_N set to ``eps`` (and W to ``W``), δ and the bounds re-derived
    consistently, and no proof claimed."""
    doc = copy.deepcopy(doc)
    c = doc["certificates"][0]
    c["eps_N"] = eps
    if W is not None:
        c["W"] = np.asarray(W, dtype=float).tolist()
    n = theorem1_numbers(lam_min_Q=c["lam_min_Q"], lam_max_P=c["lam_max_P"],
                         lam_min_P=c["lam_min_P"], PB_norm=c["PB_norm"], c0=c["c0"],
                         kappa=c["kappa"], nu=c["nu"], lam_max_F_inv=c["lam_max_F_inv"],
                         lam_min_F_inv=c["lam_min_F_inv"],
                         W_norm=float(np.linalg.norm(c["W"])), eps_N=eps, gamma=c["gamma"])
    for key in ("delta", "x_bound", "W_tilde_bound"):
        c[key] = n[key] * (1 + 1e-9)            # outward, as the file's numbers are
    c.pop("eps_N_argmax", None)
    c["status"]["eps_N"] = {"status": "sampled", "method": "tampered", "direction": "upper"}
    return doc


def _audit_arm(doc: dict) -> np.ndarray:
    arm = np.array(doc["certificates"][0]["S"]["arm"]["lower"], dtype=float)
    for name, value in AUDIT_POINT["arm"].items():
        arm[PARAM_NAMES.index(name)] = value
    return arm


def test_the_file_eps_is_proved_and_holds_at_the_audit_point(untampered, document,
                                                              paper_scenario):
    """The regression: verify's ε_N is proved on S, and the audit's point (which broke the
    sampled ε_N) is below it in interval arithmetic; no point of S is found above it."""
    cert = document["certificates"][0]
    status = cert["status"]["eps_N"]
    assert status["status"] == "proved" and status["upper"] >= status["lower"]
    assert cert["eps_N"] >= status["upper"]
    c = _read_certificate(cert, 0, paper_scenario.flnn.neurons)
    tape = interval_function(model_error_function(paper_scenario.flnn,
                                                  paper_scenario.trajectory))
    f, phi = tape([AUDIT_POINT["t"]], [*AUDIT_POINT["e"], *AUDIT_POINT["de"]],
                  _audit_arm(document), AUDIT_POINT["d"], _design_constants(c, paper_scenario))
    W = c["W"]
    r = [f[i] - sum(phi[a] * float(W[a, i]) for a in range(W.shape[0])) for i in range(2)]
    assert math.sqrt(float((r[0] ** 2 + r[1] ** 2).b)) <= cert["eps_N"]
    item = untampered.certificate("thm1", "paper").item("eps_N")
    assert item.status == SAMPLED, item.detail        # the prover was not attached


def test_the_old_sampled_eps_is_refuted_at_the_audit_point(check, document, paper_scenario):
    """The sampled certificate of before (W and ε_N = 82.1447 of tests/data) is refuted, and
    the audit's point exceeds it in interval arithmetic."""
    data = json.loads((Path(__file__).parent / "data" / "paper_weights.json").read_text())
    assert data["eps_N_sampled"] == pytest.approx(AUDIT_SAMPLED_EPS, abs=5e-5)
    doc = _with_eps(document, data["eps_N_sampled"], W=data["W"])
    c = _read_certificate(doc["certificates"][0], 0, paper_scenario.flnn.neurons)
    tape = interval_function(model_error_function(paper_scenario.flnn,
                                                  paper_scenario.trajectory))
    f, phi = tape([AUDIT_POINT["t"]], [*AUDIT_POINT["e"], *AUDIT_POINT["de"]],
                  _audit_arm(doc), AUDIT_POINT["d"], _design_constants(c, paper_scenario))
    W = c["W"]
    r = [f[i] - sum(phi[a] * float(W[a, i]) for a in range(W.shape[0])) for i in range(2)]
    assert math.sqrt(float((r[0] ** 2 + r[1] ** 2).a)) > data["eps_N_sampled"]
    result = check(doc)
    item = result.certificate("thm1", "paper").item("eps_N")
    assert result.exit_code == 1 and item.status == VIOLATED
    assert item.counterexample["residual"] >= AUDIT_RESIDUAL - 5e-4
    assert _residual(doc, item.counterexample, paper_scenario) > data["eps_N_sampled"]


def test_eps_below_the_largest_known_residual_is_refuted(check, document, paper_scenario):
    largest = document["certificates"][0]["status"]["eps_N"]["lower"]
    doc = _with_eps(document, 0.995 * largest)
    result = check(doc)
    item = result.certificate("thm1", "paper").item("eps_N")
    assert result.exit_code == 1 and item.status == VIOLATED
    claimed = doc["certificates"][0]["eps_N"]
    assert item.counterexample["residual"] > claimed
    assert _residual(doc, item.counterexample, paper_scenario) > claimed


def test_changed_W_is_refuted(check, document, paper_scenario):
    doc = copy.deepcopy(document)
    doc["certificates"][0]["W"][0][0] += 50.0
    result = check(doc)
    item = result.certificate("thm1", "paper").item("eps_N")
    assert result.exit_code == 1 and item.status == VIOLATED
    assert _residual(doc, item.counterexample, paper_scenario) > doc["certificates"][0]["eps_N"]


def test_P_that_does_not_solve_its_lyapunov_equation_is_refuted(check, document):
    doc = copy.deepcopy(document)
    doc["certificates"][0]["P"][0][0] *= 1.01
    result = check(doc)
    item = result.certificate("thm1", "paper").item("lyapunov")
    assert result.exit_code == 1 and item.status == VIOLATED
    assert item.counterexample["entry"] is not None


def test_eps_lowered_but_above_every_point_is_not_refuted(check, document):
    largest = document["certificates"][0]["status"]["eps_N"]["lower"]
    for eps in (largest + 1.0, largest + 0.05):
        result = check(_with_eps(document, eps))
        cert = result.certificate("thm1", "paper")
        assert result.exit_code == 3, result.summary_lines()
        assert cert.item("eps_N").status == SAMPLED
        assert cert.item("delta").status == PROVED


def test_a_not_certifiable_file_is_consistent_and_a_false_verdict_refuted(check, document):
    """The file says 'not certifiable': its certificate must not close (proved exactly), and
    a file that claims so for a certificate that does close is refuted."""
    cert = check(document).certificate("thm1", "paper")
    assert document["certificates"][0]["verdict"] == "not certifiable"
    assert cert.item("closure").status == PROVED
    doc = copy.deepcopy(document)
    x = doc["certificates"][0]["S"]["x"]
    x["half_widths"] = [1e4 * v for v in x["half_widths"]]
    assert check(doc).certificate("thm1", "paper").item("closure").status == VIOLATED


def test_the_prover_proves_a_true_eps_and_refutes_a_false_one(document, paper_scenario):
    """The branch and bound of :func:`flnn_sym.certify.recheck.prove_eps_N` on a small S (so that
    it takes seconds): a claim above its proved maximum is proved, one below a point of S is
    refuted with that point."""
    from flnn_sym.proof import proof_set, prove_max, residual_objective

    small = {"x_box": [0.02, 0.02, 0.05, 0.05], "t_final": 0.5}
    cert = copy.deepcopy(document["certificates"][0])
    own = document["certificates"][0]["S"]
    S = _read_set({"S": {**own, "x": {"kind": "box", "half_widths": small["x_box"]},
                           "time": {"kind": "[0, T]", "t_final": small["t_final"]}}}, "",
                    paper_scenario)
    scenario = dataclasses.replace(
        paper_scenario, verify=dataclasses.replace(paper_scenario.verify,
                                                   x_box=tuple(small["x_box"])),
        simulation=dataclasses.replace(paper_scenario.simulation, t_final=small["t_final"]))
    truth = prove_max(proof_set(scenario), residual_objective(np.array(cert["W"])),
                      rtol=0.02, workers=1, time_limit=60)
    cert["eps_N"] = truth.upper * 1.03
    proof = prove_eps_N(cert, paper_scenario, S, seconds=60, workers=1)
    assert proof is not None and proof["status"] == PROVED, proof
    cert["eps_N"] = truth.lower * 0.99
    proof = prove_eps_N(cert, paper_scenario, S, seconds=60, workers=1)
    assert proof is not None and proof["status"] == VIOLATED and proof["value"] > cert["eps_N"]
    assert prove_eps_N(cert, paper_scenario, S, seconds=0) is None


def test_c0_and_m_are_rederived(inertia, document, paper_scenario):
    c = _read_certificate(document["certificates"][0], 0, 9)
    S = _read_set(document["certificates"][0], "", paper_scenario)
    assert [i.status for i in _inertia_items(c, inertia, S)] == [PROVED, PROVED]
    low = {**c, "c0": 0.5 * inertia.c0_sampled, "m": 2 * inertia.m_sampled}
    items = _inertia_items(low, inertia, S)
    assert [i.status for i in items] == [VIOLATED, VIOLATED]
    assert set(items[1].counterexample["arm"]) == {"m1", "m2"}


# --------------------------------------------------------------------------- quick ones
def _minimal(paper_scenario) -> dict:
    box = paper_scenario.uncertainty
    S = {"x": {"kind": "box", "half_widths": list(paper_scenario.verify.x_box)},
         "arm": {"kind": "box", "lower": list(box.lower()), "upper": list(box.upper())},
         "disturbance": [[0.0, 1.0], [0.0, 1.0]],
         "time": {"kind": "[0, T]", "t_final": 20.0}}
    return {"format": FORMAT, "scenario_toml": scenario_to_toml(paper_scenario),
            "certificates": [{"theorem": "thm1", "name": "x", "S": S,
                              "claim": "comparison bound on [0, T]"}]}


@pytest.mark.fast
@pytest.mark.parametrize("tamper, field", [
    (lambda d: d["certificates"][0], "certificates[0].kp"),
    (lambda d: d["certificates"][0].pop("S"), "'certificates[0].S'"),
    (lambda d: d["certificates"][0]["S"]["time"].__setitem__("kind", "forever"),
     "certificates[0].S.time.kind"),
    (lambda d: d["certificates"][0]["S"]["x"].__setitem__("kind", "ball"),
     "certificates[0].S.x"),
    (lambda d: d["certificates"][0]["S"]["arm"].__setitem__("kind", "point"),
     "certificates[0].S.arm.kind"),
    (lambda d: d.__setitem__("format", "other"), "'format'"),
    (lambda d: d.__setitem__("scenario_toml", "name = ["), "'scenario_toml'"),
    (lambda d: d["certificates"][0]["S"]["arm"].__setitem__("lower", [1.0]),
     "certificates[0].S.arm.lower"),
])
def test_a_malformed_file_is_one_line_naming_the_field(paper_scenario, tamper, field):
    doc = _minimal(paper_scenario)
    tamper(doc)
    with pytest.raises(CertificateFileError) as err:
        R.check_certificate(doc)
    assert field in str(err.value) and "\n" not in str(err.value)


@pytest.mark.fast
def test_a_false_definiteness_claim_is_refuted_by_a_vector():
    from flnn_sym.proof import exact

    S = exact.rational_matrix(np.diag([1.0, -1e-3]))
    item = _definite_item("x", S, "claim")
    assert item.status == VIOLATED
    x = np.array(item.counterexample["x"])
    assert x @ np.diag([1.0, -1e-3]) @ x < 0
    assert _definite_item("x", exact.rational_matrix(np.eye(2)), "claim").status == PROVED
    assert _definite_item("x", exact.rational_matrix(np.diag([1.0, 0.0])),
                            "claim").status == INCONCLUSIVE


@pytest.mark.fast
def test_derived_claims_are_judged_against_the_enclosure():
    import mpmath

    value = mpmath.iv.mpf([1.0, 1.0 + 1e-15])
    assert _derived_item("lam", 0.5, value, "lower").status == PROVED
    assert _derived_item("lam", 1.5, value, "lower").status == VIOLATED
    assert _derived_item("lam", 1.0 + 5e-16, value, "lower").status == INCONCLUSIVE
    assert _derived_item("delta", 1.5, value, "upper").status == PROVED
    assert _derived_item("delta", 0.5, value, "upper").status == VIOLATED


@pytest.mark.fast
def test_the_overall_status():
    item = {s: RecheckItem("x", s, "") for s in (PROVED, VIOLATED, SAMPLED,
                                                    INCONCLUSIVE)}
    sampled = CertificateRecheck("thm1", "a", (item[PROVED], item[SAMPLED]))
    assert sampled.status == SAMPLED
    assert RecheckResult("s", (sampled,)).exit_code == 3       # 0 only when all is proved
    cert = CertificateRecheck("thm1", "a", (item[SAMPLED], item[INCONCLUSIVE]))
    assert cert.status == INCONCLUSIVE
    result = RecheckResult("s", (cert, CertificateRecheck("thm1", "b", (item[VIOLATED],))))
    assert result.exit_code == 1 and result.summary_lines()[-1].endswith("(exit 1)")
    assert RecheckResult("s", (CertificateRecheck("thm1", "a", (item[PROVED],)),)
                           ).exit_code == 0
    assert json.loads(json.dumps(result.as_dict()))["status"] == VIOLATED


def test_the_command_exits_1_on_a_tampered_file(document, inertia, monkeypatch, tmp_path,
                                                capsys):
    from flnn_sym.cli import main

    original = R.check_certificate
    monkeypatch.setattr(R, "_inertia", lambda S: inertia)
    monkeypatch.setattr(R, "check_certificate",
                        lambda doc, **kw: original(doc, search_points=SEARCH,
                                                   **{**kw, "prove_seconds": 0}))
    doc = copy.deepcopy(document)
    doc["certificates"][0]["P"][0][0] *= 1.01
    path = tmp_path / "certificate.json"
    path.write_text(json.dumps(doc))
    assert main(["check-certificate", str(path)]) == 1
    out = capsys.readouterr().out
    assert "VIOLATED lyapunov" in out and out.rstrip().endswith("violated (exit 1)")


# --------------------------------------------------------------------------- Theorem 2
@pytest.fixture(scope="module")
def document_thm2(paper_scenario):
    """The certificate file of the paper scenario's Theorem 2 for the simulated arm (η proved
    for every x; re-derived in seconds, where every arm of the box takes minutes)."""
    return _one_certificate(paper_scenario, "thm2", "simulated arm")


def test_theorem2_certificate_with_a_global_eta_is_proved(document_thm2, inertia, monkeypatch):
    monkeypatch.setattr(R, "_inertia", lambda S: inertia)
    cert = document_thm2["certificates"][0]
    assert cert["status"]["eta"]["status"] == "proved" and cert["status"]["eta"]["global"]
    result = R.check_certificate(document_thm2, search_points=SEARCH)
    assert result.exit_code == 0, result.summary_lines()
    items = {i.id: i for i in result.certificates[0].items}
    assert items["eta"].status == PROVED and items["closure"].status == PROVED


def test_theorem2_eta_lowered_is_refuted_on_the_true_arm(document_thm2, inertia, monkeypatch):
    monkeypatch.setattr(R, "_inertia", lambda S: inertia)
    doc = copy.deepcopy(document_thm2)
    cert = doc["certificates"][0]
    cert["eta"] = [cert["eta"][0] * 0.5, cert["eta"][1], cert["eta"][2]]
    result = R.check_certificate(doc, search_points=SEARCH)
    assert result.exit_code == 1
    items = {i.id: i for i in result.certificates[0].items}
    assert items["eta"].status == VIOLATED
    point = items["eta"].counterexample
    assert point["arm"] == {} and point["residual"] > point["threshold"]   # the true arm


def test_a_spectral_PB_norm_is_accepted_and_one_below_it_refuted(document):
    """The sharper certificate claims only PB_norm >= ‖PB‖₂; a value below is refuted."""
    c = _read_certificate(document["certificates"][0], 0, 9)
    PB = c["P"][:, 2:4]
    sigma = float(np.linalg.svd(PB, compute_uv=False)[0])
    assert sigma < 0.99 * float(np.linalg.norm(PB))
    ok = {i.id: i for i in _matrix_items({**c, "PB_norm": sigma * (1 + 1e-9)})}
    assert ok["PB_norm"].status == PROVED
    bad = {i.id: i for i in _matrix_items({**c, "PB_norm": sigma * (1 - 1e-6)})}
    assert bad["PB_norm"].status == VIOLATED
    x = np.array(bad["PB_norm"].counterexample["x"])
    assert np.linalg.norm(PB @ x) > sigma * (1 - 1e-6) * np.linalg.norm(x)


@pytest.mark.fast
@pytest.mark.parametrize("value", ["-1", "nan", "1e9"])
def test_prove_seconds_is_validated(tmp_path, capsys, value):
    from flnn_sym.cli import main

    path = tmp_path / "certificate.json"
    path.write_text("{}")
    assert main(["check-certificate", str(path), "--prove-seconds", value]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--prove-seconds" in err


# --------------------------------------------------------------------------- malformed files
@pytest.fixture
def complete(paper_scenario):
    """A whole, well-typed file: the minimal one with one certificate of each theorem."""
    return complete_document(paper_scenario)


@pytest.mark.fast
def test_a_well_typed_file_is_read_whole(complete):
    thm1, thm2 = _read(complete)
    assert thm1["argmax"]["arm"] == {"m1": 0.5, "m2": 2.0} and thm1["lam"] == 0.5
    assert thm2["Gamma"].shape == (5, 5) and thm2["Delta_tilde_bound"] == 3.0
    not_applying = copy.deepcopy(complete)
    for key in ("lam", "delta", "x_bound", "W_tilde_bound"):
        not_applying["certificates"][0][key] = None      # as verify writes them then
    not_applying["certificates"][0]["applies"] = False
    assert _read(not_applying)[0]["lam"] is None


def _set(path, value):
    def tamper(doc):
        node = doc
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return tamper


def _drop(path):
    def tamper(doc):
        node = doc
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]
    return tamper


MALFORMED = [   # (tamper, the field named, a part of the rule)
    (_drop(("certificates", 0, "status")), "certificates[0].status", "is missing"),
    (_drop(("certificates", 1, "status", "eta")), "certificates[1].status.eta", "is missing"),
    (_set(("certificates", 0, "status"), "proved"), "certificates[0].status",
     "must be a JSON object"),
    (_set(("certificates", 0, "lam"), None), "certificates[0].lam", "(got null)"),
    (_set(("certificates", 1, "Delta_tilde_bound"), None),
     "certificates[1].Delta_tilde_bound", "(got null)"),
    (_set(("certificates", 0, "nu"), "0.5"), "certificates[0].nu", "the string '0.5'"),
    (_set(("certificates", 0, "P", 1, 2), "0.5"), "certificates[0].P[1][2]", "JSON number"),
    (_set(("certificates", 0, "kp"), 10**400), "certificates[0].kp", "an integer of 401 digits"),
    (_set(("certificates", 0, "W", 3, 0), 10**400), "certificates[0].W[3][0]",
     "an integer of 401 digits"),
    (_set(("certificates", 0, "c0"), True), "certificates[0].c0", "the boolean true"),
    (_set(("certificates", 1, "eta"), [1.0, 2.0]), "certificates[1].eta", "got 2 entries"),
    (_set(("certificates", 1, "Gamma", 0), 5.0), "certificates[1].Gamma[0]", "shape (5, 5)"),
    (_set(("certificates", 0, "applies"), 1), "certificates[0].applies", "true or false"),
    (_set(("certificates", 0, "name"), ["paper"]), "certificates[0].name", "must be a string"),
    (_drop(("certificates", 0, "verdict")), "certificates[0].verdict", "is missing"),
    (_set(("certificates", 0, "status", "eps_N", "arms"), "all"),
     "certificates[0].status.eps_N.arms", "'true' or 'box'"),
    (_set(("certificates", 1, "status", "eta", "global"), "yes"),
     "certificates[1].status.eta.global", "true or false"),
    (_set(("certificates", 0, "eps_N_argmax", "t"), 10**400),
     "certificates[0].eps_N_argmax.t", "401 digits"),
    (_set(("certificates", 0, "eps_N_argmax", "arm"), {"m3": 1.0}),
     "certificates[0].eps_N_argmax.arm", "must name parameters"),
    (_set(("certificates", 0, "theorem"), {"thm1": 1}), "certificates[0].theorem",
     "an object"),
    (_set(("certificates", 0), [1, 2]), "certificates[0]", "must be a JSON object"),
    (_set(("certificates", 0, "S", "time"), 20.0), "certificates[0].S.time",
     "must be an object"),
    (_set(("certificates", 0, "S", "time", "t_final"), -1.0), "certificates[0].S.time.t_final",
     "must lie in (0, 1e+06]"),
    (_set(("certificates", 0, "S", "arm", "lower", 0), -0.4), "certificates[0].S.arm",
     "must hold arms only"),
    (_set(("certificates", 0, "S", "arm", "upper", 4), 2.0), "certificates[0].S.arm",
     "within its link"),
    (_set(("certificates", 1, "S", "disturbance"), [[1.0, 0.0], [0.0, 1.0]]),
     "certificates[1].S.disturbance", "lo <= hi"),
    (_set(("certificates", 0, "S", "x", "half_widths", 0), "0.5"),
     "certificates[0].S.x.half_widths[0]", "the string '0.5'"),
    (_set(("certificates", 1, "claim"), "forever"), "certificates[1].claim",
     "must be 'ultimate bound' or"),
    (_drop(("certificates", 1, "S", "time", "kind")), "certificates[1].S.time.kind",
     "must be 't >= 0' or '[0, T]'"),
    (_set(("scenario_toml",), "x = " + "[" * 3000 + "]" * 3000), "scenario_toml",
     "at most 32 deep"),
    (_set(("scenario_toml",), 3), "scenario_toml", "must be a string"),
]


@pytest.mark.fast
@pytest.mark.parametrize("tamper, field, rule", MALFORMED,
                         ids=[f"{f}:{r}" for _, f, r in MALFORMED])
def test_a_missing_or_ill_typed_field_is_malformed(complete, tamper, field, rule):
    """Malformed (exit 2) names the field, where these gave 'violated' or 'inconclusive' (a
    deleted status, a null λ) or a traceback (a 401-digit integer)."""
    tamper(complete)
    with pytest.raises(CertificateFileError) as info:
        _read(complete)
    assert info.value.field == field and rule in str(info.value), str(info.value)
    assert "\n" not in str(info.value)
    with pytest.raises(CertificateFileError):            # and so does the whole check
        R.check_certificate(complete, prove_seconds=0)


@pytest.mark.fast
@pytest.mark.parametrize("label, content, rule", [
    ("10^5-deep arrays", "[" * 100_000 + "]" * 100_000, "at most 32 deep"),
    ("10^5-deep objects", '{"a": ' * 100_000 + "1" + "}" * 100_000, "at most 32 deep"),
    ("a 100,000-digit integer", '{"format": ' + "7" * 100_000 + "}", "at most 1000 digits"),
    ("NaN", '{"format": NaN}', "NaN is not a JSON number"),
    ("-Infinity", '{"format": -Infinity}', "-Infinity is not a JSON number"),
    ("not JSON", '{"format": ', "must be a JSON certificate file"),
    ("an array", "[1, 2]", "must hold a JSON object"),
    ("not UTF-8", b'{"format": "\xff"}', "must be UTF-8 text"),
])
def test_a_file_beyond_the_reader_s_limits_is_malformed(tmp_path, label, content, rule):
    path = tmp_path / "certificate.json"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    with pytest.raises(CertificateFileError) as info:
        read_certificate_file(path)
    assert rule in str(info.value) and "\n" not in str(info.value), str(info.value)


@pytest.mark.fast
def test_the_file_is_read_with_a_size_limit(tmp_path, monkeypatch):
    """/dev/zero never ends; a file one byte over the limit is refused unparsed."""
    if Path("/dev/zero").exists():
        with pytest.raises(CertificateFileError, match="at most 67108864 bytes"):
            read_certificate_file("/dev/zero")
    monkeypatch.setattr(recheck_file, "MAX_CERTIFICATE_BYTES", 100)
    path = tmp_path / "certificate.json"
    path.write_text('{"format": "' + "x" * 100 + '"}')
    with pytest.raises(CertificateFileError, match="at most 100 bytes"):
        read_certificate_file(path)
    path.write_text('{"format": "x"}')
    assert read_certificate_file(path) == {"format": "x"}


@pytest.mark.fast
def test_nesting_in_strings_does_not_count(tmp_path):
    path = tmp_path / "certificate.json"
    path.write_text(json.dumps({"a": "[" * 100 + '\\"{' * 50, "b": [[[1]]]}))
    assert read_certificate_file(path)["b"] == [[[1]]]


@pytest.mark.fast
@pytest.mark.parametrize("label, make", [
    ("deep JSON", lambda doc: "[" * 100_000 + "]" * 100_000),
    ("huge integer", lambda doc: json.dumps(doc).replace('"format"', '"n": ' + "1" * 100_000
                                                        + ', "format"', 1)),
    ("401-digit number", lambda doc: json.dumps(doc).replace('"kp": 4.0', '"kp": ' + "9" * 401)),
    ("string number", lambda doc: json.dumps(doc).replace('"kp": 4.0', '"kp": "4.0"')),
    ("no status", lambda doc: json.dumps(doc).replace('"status": {"eps_N"', '"statu": {"eps_N"')),
    ("null lam", lambda doc: json.dumps(doc).replace('"lam": 0.5', '"lam": null', 1)),
    ("deep scenario_toml", lambda doc: json.dumps(
        {**doc, "scenario_toml": "x = " + "[" * 3000 + "]" * 3000})),
])
def test_the_command_exits_2_on_a_malformed_file(label, make, complete, tmp_path, capsys):
    """Exit 1 reads as 'violated' and 3 as 'held on samples' or 'inconclusive': a malformed file
    is neither."""
    from flnn_sym.cli import main

    path = tmp_path / "certificate.json"
    text = make(complete)
    assert text != json.dumps(complete)
    path.write_text(text)
    assert main(["check-certificate", str(path), "--prove-seconds", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("flnn-sym: error: ") and "Traceback" not in err
