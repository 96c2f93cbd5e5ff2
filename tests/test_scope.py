"""A limsup is claimed only when every constant it rests on holds for every t >= 0.

An aperiodic τ_d (or q_d) leaves η proved on [0, T] alone: the certificate then claims the
comparison bound (20) on [0, T], never an ultimate bound; verify says so (inconclusive, exit 3),
the certificate file says so as data, and check-certificate refutes a file whose claim is wider
than the domain of its proofs.
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import replace

import numpy as np
import pytest

from flnn_sym.certify import recheck as R
from flnn_sym.certify.certificates import theorem2_certificate
from flnn_sym.certify.eta_bound import prove_eta
from flnn_sym.certify.recheck_file import CertificateFileError, _scenario_of, _Set
from flnn_sym.certify.recheck_items import _claim_item
from flnn_sym.certify.recheck_results import RecheckResult
from flnn_sym.design.controller import controller_design
from flnn_sym.scenario import scenario_to_toml
from flnn_sym.verify import certificate_document, verify
from flnn_sym.verify.certificate_file import scenario_hash
from flnn_sym.verify.checks.assumptions import _static_horizon
from flnn_sym.verify.results import PROOF_CHECKS
from flnn_sym.verify.scope import EVERY_T, HORIZON, ON_HORIZON, ULTIMATE, claim_of, scope_of
from flnn_sym.verify.verdict import INCONCLUSIVE, PROVED, VIOLATED

SLOW_ENVELOPE = "2*cos(0.5*pi*t) + 20*sin(0.01*t)^2*sin(1.4142135623730951*t)^2"
"""Bounded by 22, not periodic: ‖f‖ exceeds the η of [0, 20] near t = 147.7."""

GROWING = "2*cos(0.5*pi*t)*(1 + 0.1*t)"
"""Unbounded as t → ∞: no η holds for every t."""

APERIODIC = [SLOW_ENVELOPE, GROWING,
             "sin(t) + sin(sqrt(2)*t)",          # quasi-periodic: incommensurable periods
             "sin(t^2)",                          # a chirp
             "2*exp(-t)"]                         # decaying
"""Disturbances of joint 2 for which no period can be proved."""


def _with_tau(scenario, tau2: str, q_d=None):
    traj = scenario.trajectory
    return replace(scenario, trajectory=replace(traj, tau_d=(traj.tau_d[0], tau2),
                                                q_d=q_d or traj.q_d))


def _thm2(scenario, eta):
    design = controller_design(scenario)
    cert = theorem2_certificate(design=design, Q=scenario.matrix("theorem1.Q"), fit=eta,
                                label="simulated arm",
                                proof={"eta": {**eta.as_dict(), "global": True}})
    return replace(cert, scope=scope_of(cert, scenario))


@pytest.mark.slow
@pytest.mark.parametrize("tau2", APERIODIC)
def test_an_aperiodic_disturbance_claims_no_limsup(paper_scenario, tau2):
    scenario = _with_tau(paper_scenario, tau2)
    eta = prove_eta(scenario, arms="true")
    assert eta.domain == HORIZON
    cert = _thm2(scenario, eta)
    assert cert.scope["time"] == {"kind": HORIZON, "t_final": 20.0,
                                  "reason": "no period of τ_d2 could be proved"}
    assert claim_of(cert.scope) == ON_HORIZON
    check = _static_horizon(cert)
    assert check.status == INCONCLUSIVE
    assert "no limsup" in check.detail and "[0, 20]" in check.detail


def test_an_aperiodic_reference_claims_no_limsup(paper_scenario):
    scenario = _with_tau(paper_scenario, paper_scenario.trajectory.tau_d[1],
                         q_d=("cos(t)", "-sin(sqrt(2)*t) + 0.1*sin(t)"))
    eta = prove_eta(scenario, arms="true")
    assert eta.domain == HORIZON
    cert = _thm2(scenario, eta)
    assert claim_of(cert.scope) == ON_HORIZON
    assert "q̇_d" in cert.scope["time"]["reason"]


@pytest.mark.fast
def test_the_periodic_default_claims_the_ultimate_bound(paper_scenario):
    cert = _thm2(paper_scenario, prove_eta(paper_scenario, arms="true"))
    assert cert.scope["time"]["kind"] == EVERY_T
    assert cert.scope["x"] == {"kind": "every x"}
    assert cert.scope["arm"]["kind"] == "point"
    assert cert.scope["arm"]["lower"] == list(paper_scenario.robot_true.vector())
    assert claim_of(cert.scope) == ULTIMATE
    assert _static_horizon(cert).status == PROVED


@pytest.mark.fast
def test_the_horizon_check_is_part_of_every_proof():
    assert all("assumption.horizon" in checks for checks in PROOF_CHECKS.values())


@pytest.fixture(scope="module")
def aperiodic_verification(paper_scenario):
    """verify of Theorem 2 with the slowly modulated τ_d₂ (no tightening, for speed)."""
    scenario = _with_tau(paper_scenario, SLOW_ENVELOPE)
    report = verify(scenario=scenario, controllers=("thm2",), tighten=False, log=lambda _: None)
    return scenario, report


@pytest.mark.slow
def test_verify_of_an_aperiodic_disturbance_is_inconclusive_and_claims_no_limsup(
        aperiodic_verification):
    scenario, report = aperiodic_verification
    assert report.exit_code == 3
    lines = report.summary_lines()
    assert not any("limsup ||x|| <=" in line for line in lines)
    assert any("no limsup is proved" in line for line in lines)
    controller = report.controller("thm2")
    labels = [cv.label for cv in controller.certificates]
    assert labels[:2] == ["paper", "simulated arm"]       # the box first, then the true arm
    assert controller.certificates[0].certificate.scope["arm"]["kind"] == "box"
    for cv in controller.certificates:
        assert cv.verdict == INCONCLUSIVE
        assert {c.id: c.status for c in cv.checks}["assumption.horizon"] == INCONCLUSIVE
    document = json.loads(json.dumps(certificate_document(report, scenario)))
    assert all(c["claim"] == ON_HORIZON and c["S"]["time"]["kind"] == HORIZON
               for c in document["certificates"])


@pytest.mark.slow
def test_check_certificate_refutes_a_claim_wider_than_its_proofs(aperiodic_verification):
    scenario, report = aperiodic_verification
    document = json.loads(json.dumps(certificate_document(report, scenario)))
    document["certificates"] = [c for c in document["certificates"]
                                if c["name"] == "simulated arm"]
    wide = copy.deepcopy(document)
    wide["certificates"][0]["claim"] = ULTIMATE
    result = R.check_certificate(wide, search_points=256, prove_seconds=0)
    item = result.certificates[0].item("claim")
    assert item.status == VIOLATED and "wider than its proofs' domain" in item.detail
    assert result.exit_code == 1
    # the same file edited throughout to claim every t >= 0 is refuted by a point after T
    edited = copy.deepcopy(wide)
    cert = edited["certificates"][0]
    cert["S"]["time"] = {"kind": EVERY_T}
    cert["status"]["eta"]["domain"] = EVERY_T
    result = R.check_certificate(edited, search_points=256, prove_seconds=0)
    assert result.certificates[0].item("claim").status == PROVED     # consistent claims
    eta_item = result.certificates[0].item("eta")
    assert eta_item.status == VIOLATED
    assert eta_item.counterexample["t"] > 20.0


@pytest.mark.fast
def test_an_unknown_claim_is_malformed(paper_scenario):
    c = {"raw": {"claim": "forever"}, "index": 0, "theorem": "thm2"}
    S = _Set(x_box=np.ones(4), lower=np.zeros(8), upper=np.zeros(8),
               disturbance=np.zeros((2, 2)), t_final=20.0)
    with pytest.raises(CertificateFileError, match="claim"):
        _claim_item(c, S)


@pytest.mark.fast
def test_a_certificate_for_another_scenario_is_refuted_with_the_fields_named(paper_scenario):
    document = {"scenario_toml": scenario_to_toml(paper_scenario)}
    same, item = _scenario_of(document, paper_scenario)
    assert item.status == PROVED and same is paper_scenario
    other = replace(paper_scenario, gains=replace(paper_scenario.gains, kp=41.0),
                    trajectory=replace(paper_scenario.trajectory, tau_d=("0", "0")))
    given, item = _scenario_of(document, other)
    assert given is other and item.status == VIOLATED
    assert "gains.kp" in item.detail and "trajectory.tau_d" in item.detail
    assert "robot" not in item.detail                        # only the fields that differ
    embedded, item = _scenario_of(document, None)
    assert item is None and embedded == paper_scenario


@pytest.mark.fast
def test_the_recheck_prints_the_scenario_content_hash(paper_scenario):
    text = scenario_to_toml(paper_scenario)
    result = RecheckResult(scenario="paper", certificates=(),
                             scenario_sha256=scenario_hash(text))
    assert hashlib.sha256(text.encode()).hexdigest() in result.summary_lines()[0]
