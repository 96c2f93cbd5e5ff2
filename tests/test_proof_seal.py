"""Seals on stored proofs (flnn_sym/proof/seal.py), the exact upward square root of η's
proof and the libm check of the prover.

A stored proof whose bound was lowered into [attained, proved] passes every consistency test
but the seal: it must never be read back. Shipped entries are read only when their digest is
listed; the list must match the shipped files.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import replace
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from flnn_sym.certify import eta_bound
from flnn_sym.proof import libm, proof_set, seal, store
from flnn_sym.scenario import load_scenario

W_PAPER = np.array(json.loads((Path(__file__).parent / "data" / "paper_weights.json")
                              .read_text())["W"])


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(store, "SHIPPED", tmp_path / "none")
    return tmp_path


@pytest.fixture(scope="module")
def ps():
    sc = load_scenario()
    small = replace(sc, verify=replace(sc.verify, x_box=(0.02, 0.02, 0.05, 0.05)),
                    simulation=replace(sc.simulation, t_final=0.5))
    return proof_set(small, time="horizon")


@pytest.mark.fast
def test_a_sealed_entry_holds_and_an_edited_one_does_not(cache):
    entry = {"format": "x", "bound": {"upper": 37.13, "lower": 35.0}}
    stored = seal.sealed(entry)
    assert seal.seal_holds(stored)
    key = cache / seal.KEY_NAME
    assert oct(key.stat().st_mode & 0o777) == "0o600" and len(key.read_bytes()) == 32
    edited = json.loads(json.dumps(stored))
    edited["bound"]["upper"] = 35.44                   # into [attained, proved]: plausible
    assert not seal.seal_holds(edited)
    assert not seal.seal_holds(entry)                  # no seal at all
    other = "1" if stored["seal"][-1] == "0" else "0"   # a digit that differs (the key is random)
    assert not seal.seal_holds({**stored, "seal": stored["seal"][:-1] + other})


@pytest.mark.fast
def test_an_entry_from_another_cache_does_not_hold(cache, tmp_path_factory, monkeypatch):
    stored = seal.sealed({"format": "x", "value": 1.0})
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path_factory.mktemp("other")))
    assert not seal.seal_holds(stored)


@pytest.mark.fast
def test_without_a_cache_nothing_is_sealed_or_trusted(monkeypatch, tmp_path):
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", "off")
    assert seal.sealed({"a": 1}) is None
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(blocker))
    assert seal.sealed({"a": 1}) is None and not seal.seal_holds({"a": 1, "seal": "00"})


def test_a_cached_eps_proof_with_a_lowered_bound_is_not_read(ps, cache):
    W = 0.1 * W_PAPER
    first = store.proved_eps_N(ps, W, workers=1, time_limit=30)
    (path,) = (cache / "proofs").glob("eps-*.json")
    entry = json.loads(path.read_text())
    assert seal.seal_holds(entry)
    upper, lower = entry["bound"]["upper"], entry["bound"]["lower"]
    entry["bound"]["upper"] = lower + 0.5 * (upper - lower)   # consistent, but never proved
    path.write_text(json.dumps(entry))
    again = store.proved_eps_N(ps, W, workers=1, time_limit=30)
    assert again.source == "computed" and again.eps_N >= first.eps_N * (1 - 0.05)


def test_a_shipped_entry_is_read_only_when_listed(ps, cache, monkeypatch):
    W = 0.1 * W_PAPER
    store.proved_eps_N(ps, W, workers=1, time_limit=30)
    (path,) = (cache / "proofs").glob("eps-*.json")
    shipped = cache / "shipped"
    shipped.mkdir()
    entry = json.loads(path.read_text())
    entry.pop("seal")
    target = shipped / path.name
    target.write_text(json.dumps(entry))
    path.unlink()
    monkeypatch.setattr(store, "SHIPPED", shipped)
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", "off")
    from flnn_sym.proof import shipped as listed

    monkeypatch.setattr(listed, "DIGESTS", {})
    assert store.proved_eps_N(ps, W, workers=1, time_limit=30).source == "computed"
    monkeypatch.setattr(listed, "DIGESTS", {target.name: seal.file_digest(target.read_bytes())})
    assert store.proved_eps_N(ps, W, workers=1).source == "shipped"
    entry["bound"]["upper"] *= 0.99
    target.write_text(json.dumps(entry))              # listed name, other bytes
    assert store.proved_eps_N(ps, W, workers=1, time_limit=30).source == "computed"


@pytest.mark.fast
def test_the_shipped_digests_list_exactly_the_shipped_files():
    from flnn_sym.proof.shipped import DIGESTS

    files = {p.name: seal.file_digest(p.read_bytes()) for p in store.SHIPPED.glob("*.json")}
    assert files == DIGESTS


@pytest.mark.fast
def test_the_shipped_suprema_are_the_default_scenario_s():
    """Fails when eta_bound, inertia or the model change without ``python -m
    flnn_sym.certify.eta_bound`` (the default verification would prove every arm afresh)."""
    sc = load_scenario()
    nominal = np.asarray(sc.robot_nominal.vector(), dtype=float)
    true_arm = np.asarray(sc.robot_true.vector(), dtype=float)
    for lo, hi in ((sc.uncertainty.lower(), sc.uncertainty.upper()), (true_arm, true_arm)):
        key = eta_bound.sups_key(nominal, lo, hi, rtol=eta_bound.ETA_RTOL, max_boxes=20_000)
        assert eta_bound._stored_sups(key) is not None, \
            "stale: run python tools/ship.py eta"


def test_stored_suprema_with_a_lowered_bound_are_not_read(cache):
    sc = load_scenario()
    nominal = np.asarray(sc.robot_nominal.vector(), dtype=float)
    arm = np.asarray(sc.robot_true.vector(), dtype=float)
    fresh = eta_bound.arm_sups(nominal, arm, arm, rtol=eta_bound.ETA_RTOL, max_boxes=2000,
                               store=True)
    (path,) = (cache / "proofs").glob("sups-*.json")
    entry = json.loads(path.read_text())
    entry["sups"]["A"][0] *= 0.5
    path.write_text(json.dumps(entry))
    key = eta_bound.sups_key(nominal, arm, arm, rtol=eta_bound.ETA_RTOL, max_boxes=2000)
    assert eta_bound._stored_sups(key) is None
    again = eta_bound.arm_sups(nominal, arm, arm, rtol=eta_bound.ETA_RTOL, max_boxes=2000,
                               store=True)
    assert again == fresh


@pytest.mark.fast
def test_sqrt_up_is_an_upper_bound_of_the_exact_root(rng):
    values = np.concatenate([rng.random(20000) * 10.0 ** rng.integers(-300, 300, 20000),
                             [2.0, 3.0, 1e-320, 5e-324, 1.7976931348623157e308]])
    below = 0
    for v in values:
        v = float(v)
        r = eta_bound.sqrt_up(v)
        assert Fraction(r) ** 2 >= Fraction(v)
        assert r <= math.nextafter(math.sqrt(v), math.inf)      # at most one ulp up
        below += Fraction(math.sqrt(v)) ** 2 < Fraction(v)
    assert below > 1000              # round to nearest lands below the root for many of them
    assert eta_bound.sqrt_up(0.0) == 0.0 and eta_bound.sqrt_up(4.0) == 2.0


def test_the_libm_check_passes_here_and_catches_a_wrong_function():
    assert libm.libm_check().holds, libm.libm_check().summary()
    wrong_sin = libm.check_functions({"sin": lambda x: np.sin(x) * (1 + 1e-12)})
    assert not wrong_sin.holds and wrong_sin.worst["sin"]["fraction"] > 1
    wrong_exp = libm.check_functions({"exp": lambda x: np.exp(x) * (1 + 2.0 ** -40)})
    assert not wrong_exp.holds
    # a kernel that is off only for large arguments is caught too
    far = libm.check_functions({"cos": lambda x: np.where(np.abs(x) > 1e5,
                                                          np.cos(x) + 1e-9, np.cos(x))})
    assert not far.holds and abs(far.worst["cos"]["x"]) > 1e5


def test_no_eps_is_proved_where_the_libm_check_fails(ps, cache, monkeypatch):
    failing = libm.LibmCheck(holds=False, points=1, worst={"sin": {"fraction": 9.0, "x": 1.0}})
    monkeypatch.setattr(store, "libm_check", lambda: failing)
    with pytest.raises(store.LibmError, match="FAILS"):
        store.proved_eps_N(ps, 0.1 * W_PAPER, workers=1, time_limit=5)
    assert not os.path.exists(cache / "proofs")
