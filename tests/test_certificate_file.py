"""Tests of flnn_sym.verify.certificate_file: certificate.json."""

from __future__ import annotations

import dataclasses
import hashlib
import json

import numpy as np
import pytest
import tomllib

from flnn_sym.certify import recheck as R
from flnn_sym.certify.recheck_file import _read_certificate
from flnn_sym.certify.recheck_search import _design_constants
from flnn_sym.scenario import parse_scenario
from flnn_sym.verify import certificate_document, verify, write_certificate, write_verify
from flnn_sym.verify.certificate_file import FORMAT
from flnn_sym.verify.verdict import PROVED, VIOLATED


@pytest.fixture(scope="module")
def scenario(paper_scenario):
    """The default scenario with 1024 Sobol points per scale of S (a quicker fit)."""
    return dataclasses.replace(paper_scenario, verify=dataclasses.replace(
        paper_scenario.verify, samples=1024))


@pytest.fixture(scope="module")
def report(scenario, paper_bounds):
    """Theorem 2's verification (the quicker one), without tightening."""
    return verify(scenario=scenario, controllers=("thm2",), tighten=False, log=lambda *_: None)


@pytest.fixture(scope="module")
def document(report, scenario):
    return certificate_document(report, scenario)


def test_the_file_is_self_contained(document, scenario):
    assert document["format"] == FORMAT and "outward" in document["numbers"]
    assert parse_scenario(tomllib.loads(document["scenario_toml"])) == scenario
    assert document["scenario_sha256"] == hashlib.sha256(
        document["scenario_toml"].encode()).hexdigest()
    assert "S" not in document                          # every certificate carries its own
    arms = {}
    for entry in document["certificates"]:
        S = entry["S"]
        assert S["x"] == {"kind": "every x"}            # η of Theorem 2 holds for every x
        assert S["disturbance"] == [[iv.lo, iv.hi] for iv in scenario.verify.disturbance]
        assert S["time"] == {"kind": "t >= 0"}          # q_d and τ_d have a proved period
        assert entry["claim"] == "ultimate bound"
        assert entry["status"]["eta"]["domain"] == "t >= 0"
        arms[entry["name"]] = S["arm"]
    assert arms["paper"]["kind"] == "box"               # the headline: every arm of the box
    assert arms["paper"]["lower"] == list(scenario.uncertainty.lower())
    assert arms["paper"]["upper"] == list(scenario.uncertainty.upper())
    true_arm = list(scenario.robot_true.vector())
    assert arms["simulated arm"] == {"kind": "point", "names": arms["paper"]["names"],
                                     "lower": true_arm, "upper": true_arm}


def test_every_certificate_is_written_with_its_constants(document, report):
    cvs = [cv for c in report.controllers for cv in c.certificates]
    assert [(c["theorem"], c["name"]) for c in document["certificates"]] == \
        [("thm2", cv.label) for cv in cvs]
    for entry, cv in zip(document["certificates"], cvs, strict=True):
        cert = cv.certificate
        assert np.array_equal(entry["W"], cert.W) and np.array_equal(entry["P"], cert.P)
        assert np.array_equal(entry["Q"], cert.Q) and np.array_equal(entry["Gamma"], cert.Gamma)
        assert entry["eta"] == list(cert.eta) and entry["c0"] == cert.c0
        assert entry["lam_min_Q"] == cert.lam_min_Q and entry["verdict"] == cv.verdict
        # the derived numbers are moved outward, never inward
        assert entry["lam"] < cert.lam and entry["delta"] > cert.delta
        for key in ("x_bound", "W_tilde_bound", "Delta_tilde_bound"):
            assert entry[key] > getattr(cert, key)
        assert entry["kp"] == report.controllers[0].design.kp


def test_each_constant_has_a_status_method_and_direction(document):
    status = document["certificates"][0]["status"]
    # η is proved for every x (flnn_sym.certify.eta_bound), and the file says so and for which arms
    assert status["eta"]["status"] == "proved" and status["eta"]["direction"] == "upper"
    assert status["eta"]["global"] is True and status["eta"]["arms"] == "box"
    assert status["c0"]["status"] == "proved" and status["m"]["direction"] == "lower"
    assert status["lam_min_Q"] == {"status": "proved", "method": status["lam_min_Q"]["method"],
                                   "direction": "lower"}
    assert status["x_bound"]["status"] == "derived"
    assert all({"status", "method", "direction"} <= set(s) for s in status.values())


def test_a_proof_attached_to_a_certificate_is_merged(report, scenario):
    class WithProof:
        def __init__(self, cert):
            self._cert = cert
            self.proof = {"eta": {"status": "proved", "method": "branch and bound"}}

        def __getattr__(self, name):
            return getattr(self._cert, name)

    controller = report.controllers[0]
    cv = dataclasses.replace(controller.certificates[0],
                             certificate=WithProof(controller.certificates[0].certificate))
    proved = dataclasses.replace(report, controllers=(
        dataclasses.replace(controller, certificates=(cv,)),))
    status = certificate_document(proved, scenario)["certificates"][0]["status"]["eta"]
    assert status == {"status": "proved", "method": "branch and bound", "direction": "upper"}


def test_the_tightened_design_supplies_its_gains(report, scenario):
    controller = report.controllers[0]
    other = dataclasses.replace(controller.design, kp=controller.design.kp + 1)
    cv = dataclasses.replace(controller.certificates[0], design="tightened Q")
    tightened = dataclasses.replace(report, controllers=(dataclasses.replace(
        controller, certificates=(cv,), tightened={"design": other}),))
    entry = certificate_document(tightened, scenario)["certificates"][0]
    assert entry["design"] == "tightened Q" and entry["kp"] == other.kp


def test_write_verify_writes_the_certificate_deterministically(report, scenario, tmp_path):
    written = write_verify(report, out_dir=tmp_path / "a", scenario=scenario)
    assert tmp_path / "a" / "certificate.json" in written
    first = (tmp_path / "a" / "certificate.json").read_bytes()
    assert json.loads(first) == json.loads(json.dumps(certificate_document(report, scenario)))
    again = write_certificate(report, scenario, out_dir=tmp_path / "b").read_bytes()
    assert again == first
    assert not (tmp_path / "c" / "certificate.json").exists()
    write_verify(report, out_dir=tmp_path / "c")
    assert not (tmp_path / "c" / "certificate.json").exists()


def _simulated_arm(document) -> dict:
    """The file with the certificate for the simulated arm alone (its η re-derives in
    seconds; every arm of the box takes minutes)."""
    doc = json.loads(json.dumps(document))
    doc["certificates"] = [c for c in doc["certificates"] if c["name"] == "simulated arm"]
    return doc


def test_the_written_file_rechecks(document, paper_bounds, monkeypatch):
    """Theorem 2's file: proved (η re-derived for every x, so closure needs no box)."""
    monkeypatch.setattr(R, "_inertia", lambda S: paper_bounds)
    result = R.check_certificate(_simulated_arm(document), search_points=256)
    cert = result.certificates[0]
    assert result.exit_code == 0, result.summary_lines()
    assert all(i.status == PROVED for i in cert.items), result.summary_lines()


def test_a_lowered_eta_is_refuted_with_a_point(document, scenario, paper_bounds, monkeypatch):
    from flnn_sym.certify.samples import model_error_function

    monkeypatch.setattr(R, "_inertia", lambda S: paper_bounds)
    doc = _simulated_arm(document)
    # halved: below the largest ‖f(x = 0)‖ of the true arm (a 10 % cut is still true there,
    # only no longer proved: the proved η has slack)
    doc["certificates"][0]["eta"][0] *= 0.5
    result = R.check_certificate(doc, search_points=256)
    item = result.certificates[0].item("eta")
    assert result.exit_code == 1 and item.status == VIOLATED
    point = item.counterexample
    c = _read_certificate(doc["certificates"][0], 0, scenario.flnn.neurons)
    arm = np.asarray(scenario.robot_true.vector(), dtype=float)   # the claim's arm
    for name, value in point["arm"].items():
        arm[list(doc["certificates"][0]["S"]["arm"]["names"]).index(name)] = value
    f, _ = model_error_function(scenario.flnn, scenario.trajectory)(
        point["t"], [*point["e"], *point["de"]], arm, point["d"],
        _design_constants(c, scenario))
    x = np.linalg.norm([*point["e"], *point["de"]])
    d1, d2, d3 = doc["certificates"][0]["eta"]
    assert np.linalg.norm(np.array(f).ravel()) > d1 + d2 * x + d3 * x ** 2
