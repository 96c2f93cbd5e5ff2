"""Stored proofs of ε_N (flnn_sym/proof/store.py) and the target mode of the branch and bound.

A stored proof is data: it is re-checked when read (a tampered entry is not used), it is
keyed by the set (another S does not reuse it), and it is transferred to nearby weights by
√N‖W − W_c‖_F, which must be sound at points of S. The proofs here run on a small S (1/25 of
the x-box, half a second of time), where a branch and bound takes about a second.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flnn_sym.certify.samples import model_error_function
from flnn_sym.design.controller import controller_design
from flnn_sym.proof import proof_set, prove_max, residual_objective, store
from flnn_sym.scenario import PARAM_NAMES, load_scenario

W_PAPER = np.array(json.loads((Path(__file__).parent / "data" / "paper_weights.json")
                              .read_text())["W"])


@pytest.fixture(scope="module")
def small():
    sc = load_scenario()
    return replace(sc, verify=replace(sc.verify, x_box=(0.02, 0.02, 0.05, 0.05)),
                   simulation=replace(sc.simulation, t_final=0.5))


@pytest.fixture(scope="module")
def ps(small):
    return proof_set(small, time="horizon")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(store, "SHIPPED", tmp_path / "none")
    return tmp_path / "proofs"


@pytest.fixture(scope="module")
def largest_residual(small):
    """max ‖f − Wᵀφ‖ at points of the box by the CasADi model (another code path)."""
    fn = model_error_function(small.flnn, small.trajectory)
    k = controller_design(small).constants()

    def value(X, corners, W):
        worst = 0.0
        for x in X:
            p = small.robot_true.vector().copy()
            p[PARAM_NAMES.index("m1")], p[PARAM_NAMES.index("m2")] = x[5], x[6]
            for d in corners:
                f, phi = fn(x[0], x[1:5], p, d, k)
                r = np.array(f).ravel() - W.T @ np.array(phi).ravel()
                worst = max(worst, float(np.linalg.norm(r)))
        return worst
    return value


@pytest.mark.fast
def test_a_proof_is_stored_reused_and_transferred_soundly(ps, largest_residual, cache):
    W = 0.1 * W_PAPER
    first = store.proved_eps_N(ps, W, rtol=0.05, workers=1, time_limit=30)
    assert first.source == "computed" and first.bound.converged
    assert len(list(cache.glob("eps-*.json"))) == 1
    again = store.proved_eps_N(ps, W, workers=1)
    assert again.source == "cache" and again.eps_N == first.eps_N and again.transfer == 0
    # nearby weights: the stored proof plus √N‖ΔW‖_F, never below the residual at any point
    rng = np.random.default_rng(3)
    W2 = W + 1e-4 * rng.standard_normal(W.shape)
    moved = store.proved_eps_N(ps, W2, workers=1)
    assert moved.source == "cache" and moved.transfer > 0
    assert moved.eps_N >= first.eps_N + 3.0 * np.linalg.norm(W2 - W) * (1 - 1e-12)
    X = ps.lower + (ps.upper - ps.lower) * rng.random((40, ps.n))
    assert largest_residual(X, ps.d_corners, W2) <= moved.eps_N
    # weights too far away get a proof of their own
    far = store.proved_eps_N(ps, 0.2 * W_PAPER, workers=1, time_limit=30)
    assert far.source == "computed"


def test_a_tampered_or_foreign_entry_is_not_used(small, ps, cache):
    W = 0.1 * W_PAPER
    store.proved_eps_N(ps, W, workers=1, time_limit=30)
    (path,) = cache.glob("eps-*.json")
    entry = json.loads(path.read_text())
    entry["bound"]["upper"] = entry["bound"]["lower"] - 1.0           # upper below attained
    path.write_text(json.dumps(entry))
    assert store.proved_eps_N(ps, W, workers=1, time_limit=30).source == "computed"
    entry = json.loads(path.read_text())
    entry["bound"]["lower"] *= 0.9                                  # does not reproduce
    path.write_text(json.dumps(entry))
    assert store.proved_eps_N(ps, W, workers=1, time_limit=30).source == "computed"
    # another S (a wider x-box) has another key and never reads this proof
    wider = proof_set(replace(small, verify=replace(small.verify,
                                                    x_box=(0.03, 0.02, 0.05, 0.05))))
    assert store.set_key(wider) != store.set_key(ps)


def test_target_mode_proves_a_claim_with_slack_and_refutes_one_below_a_point(ps):
    W = 0.1 * W_PAPER
    # two workers share the first best point, so the gap is measured against it
    tight = prove_max(ps, residual_objective(W), rtol=0.01, workers=2, time_limit=30)
    assert tight.converged and tight.gap <= 0.01
    claim = tight.upper * 1.05
    proved = prove_max(ps, residual_objective(W), target=claim, workers=1, time_limit=30)
    assert proved.upper <= claim and proved.converged
    assert proved.boxes < tight.boxes
    assert proved.upper >= tight.lower          # both sound bounds of the same maximum
    low = prove_max(ps, residual_objective(W), target=0.99 * tight.lower, workers=1,
                    time_limit=30)
    assert low.lower > 0.99 * tight.lower


@pytest.mark.fast
@pytest.mark.parametrize("value", ["abc", "0", "-5", "inf", "nan"])
def test_the_time_limit_of_a_new_proof_is_validated(monkeypatch, value):
    from flnn_sym.scenario import ScenarioError
    from flnn_sym.verify import pipeline

    monkeypatch.setenv("FLNN_SYM_EPS_SECONDS", value)
    with pytest.raises(ScenarioError) as err:
        pipeline._eps_seconds()
    assert err.value.field == "FLNN_SYM_EPS_SECONDS" and "\n" not in str(err.value)
    monkeypatch.setenv("FLNN_SYM_EPS_SECONDS", "12.5")
    assert pipeline._eps_seconds() == 12.5
