"""The branch and bound that proves ε_N and η on S (flnn_sym/proof/bnb.py).

Soundness is checked against the CasADi model (another code path): the proved bound must be
at least the residual at the audit's counterexample point and at random points of the box;
on a small box the gap must close below 1 %; a W that breaks a claimed ε_N must be caught.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from flnn_sym.certify.samples import model_error_function
from flnn_sym.design.controller import controller_design
from flnn_sym.proof import eta_objective, proof_set, prove_max, proved_eta, residual_objective
from flnn_sym.scenario import PARAM_NAMES, load_scenario

DATA = json.loads((Path(__file__).parent / "data" / "paper_weights.json").read_text())
W_PAPER = np.array(DATA["W"])
EPS_N_SAMPLED = DATA["eps_N_sampled"]
AUDIT_POINT = np.array([16.010, -0.5, -0.174, -1.5, -1.5, 0.4, 3.45])
"""The audit's point of S where ‖f − Wᵀφ‖ = 82.956 > ε_N = 82.1447 (d = (0, 1))."""
AUDIT_VALUE = 82.956
GAP = 0.01
"""Target relative gap on the small boxes."""


@pytest.fixture(scope="module")
def scenario():
    return load_scenario()


@pytest.fixture(scope="module")
def casadi_residual(scenario):
    fn = model_error_function(scenario.flnn, scenario.trajectory)
    k = controller_design(scenario).constants()

    def value(x, W, d):
        p = scenario.robot_true.vector().copy()
        p[PARAM_NAMES.index("m1")], p[PARAM_NAMES.index("m2")] = x[5], x[6]
        f, phi = fn(x[0], x[1:5], p, d, k)
        return float(np.linalg.norm(np.array(f).ravel() - W.T @ np.array(phi).ravel()))

    def norm_f(x, d):
        p = scenario.robot_true.vector().copy()
        p[PARAM_NAMES.index("m1")], p[PARAM_NAMES.index("m2")] = x[5], x[6]
        f, _ = fn(x[0], x[1:5], p, d, k)
        return float(np.linalg.norm(np.array(f).ravel()))

    return value, norm_f


def _small_box(ps, centre, half):
    lo = np.maximum(centre - half, ps.lower)
    hi = np.minimum(centre + half, ps.upper)
    return dataclasses.replace(ps, lower=lo, upper=hi)


@pytest.fixture(scope="module")
def audit_box(scenario):
    ps = proof_set(scenario, time="horizon")
    half = np.array([0.05, 0.02, 0.02, 0.05, 0.05, 0.02, 0.05])
    return _small_box(ps, AUDIT_POINT, half)


@pytest.fixture(scope="module")
def audit_bound(audit_box):
    return prove_max(audit_box, residual_objective(W_PAPER), rtol=GAP, max_boxes=200_000,
                     batch=256, time_limit=20.0)


def test_audit_counterexample_is_below_the_proved_bound(audit_bound, casadi_residual):
    value, _ = casadi_residual
    at_audit = max(value(AUDIT_POINT, W_PAPER, d) for d in ((0, 0), (0, 1), (1, 0), (1, 1)))
    assert at_audit > EPS_N_SAMPLED            # the sampled ε_N is broken there
    assert at_audit == pytest.approx(AUDIT_VALUE, abs=1e-3)
    assert audit_bound.upper >= at_audit
    assert audit_bound.lower >= at_audit - 1e-6          # the search finds it (attained)
    assert audit_bound.converged and audit_bound.gap < GAP
    assert audit_bound.label == "proved"
    assert audit_bound.domain["time"]["kind"] == "horizon"


def test_random_points_are_below_the_proved_bound(audit_box, audit_bound, casadi_residual):
    value, _ = casadi_residual
    rng = np.random.default_rng(5)
    X = audit_box.lower + (audit_box.upper - audit_box.lower) * rng.random((200, 7))
    corners = audit_box.d_corners
    values = [value(x, W_PAPER, corners[rng.integers(len(corners))]) for x in X]
    assert max(values) <= audit_bound.upper


def test_a_broken_W_is_caught(audit_box, casadi_residual):
    value, _ = casadi_residual
    W_bad = W_PAPER.copy()
    W_bad[0, 1] += 5.0          # the constant neuron σ(1) = 0.73: f̂₂ shifts by 3.7
    r = prove_max(audit_box, residual_objective(W_bad), rtol=0.05, max_boxes=20_000,
                  batch=256, time_limit=10.0)
    x = np.array([r.argmax[n] for n in audit_box.names])
    witnessed = value(x, W_bad, r.argmax["d"])
    assert r.lower > AUDIT_VALUE + 1.0       # a point far above the claimed ε_N
    assert witnessed == pytest.approx(r.lower, rel=1e-9)
    assert r.upper >= witnessed


def test_eta_excess_is_proved_on_a_small_box(scenario, casadi_residual):
    _, norm_f = casadi_residual
    ps = proof_set(scenario, time="horizon")
    ps = _small_box(ps, np.array([9.66, -0.2, -0.42, 1.06, 0.74, 0.4, 3.45]),
                    np.array([0.05, 0.02, 0.02, 0.05, 0.05, 0.02, 0.05]))
    delta = np.array([38.049710902307744, 13.184257305792588, 9.589981304191042])
    r = prove_max(ps, eta_objective(delta), rtol=GAP, max_boxes=100_000, batch=256,
                  time_limit=20.0)
    rng = np.random.default_rng(6)
    X = ps.lower + (ps.upper - ps.lower) * rng.random((100, 7))
    for x in X:
        nx = np.linalg.norm(x[1:5])
        eta = delta[0] + delta[1] * nx + delta[2] * nx**2
        assert max(norm_f(x, d) for d in ps.d_corners) - eta <= r.upper
    assert r.converged
    raised = proved_eta(delta, r)
    assert raised[0] >= delta[0] + max(r.upper, 0.0) and raised[1:] == tuple(delta[1:])
    with pytest.raises(ValueError):
        proved_eta(delta * 0.5, r)


def test_two_workers_give_a_sound_bound(audit_box, audit_bound, casadi_residual):
    value, _ = casadi_residual
    r = prove_max(audit_box, residual_objective(W_PAPER), rtol=GAP, max_boxes=100_000,
                  batch=256, time_limit=20.0, workers=2)
    assert r.workers == 2
    assert r.upper >= audit_bound.lower and audit_bound.upper >= r.lower
    x = np.array([r.argmax[n] for n in audit_box.names])
    assert value(x, W_PAPER, r.argmax["d"]) == pytest.approx(r.lower, rel=1e-9)
    assert json.loads(json.dumps(r.as_dict()))["constants"]["W"] == W_PAPER.tolist()


@pytest.mark.fast
def test_eta_needs_non_negative_coefficients():
    with pytest.raises(ValueError):
        eta_objective([1.0, -0.5, 0.0])


def test_command_line_prints_a_sound_bound(capsys):
    from flnn_sym.proof.__main__ import main
    assert main(["--weights", str(Path(__file__).parent / "data" / "paper_weights.json"),
                 "--seconds", "0.5", "--batch", "256"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["label"] == "proved" and out["objective"] == "residual"
    assert out["upper"] >= AUDIT_VALUE          # sound even when far from converged
    assert out["domain"]["time"]["kind"] == "horizon"
