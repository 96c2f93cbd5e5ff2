"""Tests of flnn_sym/tune/store.py: the stored ``flnn-sym tune`` runs of the report.

The key changes with what the run depends on; an entry is found only by its key, re-proved
when read, and refused when its bound does not reproduce, when it is cut off or when its
key differs; a miss runs the search once and the next call reads the entry back; the
shipped entry of the default scenario is fresh.
"""

from __future__ import annotations

import dataclasses
import json

import pytest
from verify_helpers import default_report

from flnn_sym.scenario import scenario_to_toml
from flnn_sym.tune import store as tune_store

SMALL = {"theorem": "thm2", "budget": 3, "monte_carlo": 0, "levels": [1.0],
         "rate_factors": [1.0], "front_designs": 0, "verify_tuned": False}
"""Options of a search small enough for a test (seconds on a 2 s horizon)."""


def _paper_thm2_bound(scenario) -> float:
    """Theorem 2's paper bound as the verification (not the store) computes it."""
    verification = default_report(scenario)
    entry = next(c for c in verification.controllers if str(c.theorem) == "thm2")
    return float(entry.certificate("paper").certificate.x_bound)


def _entry(scenario, options, x_bound) -> dict:
    """An entry for ``scenario`` that claims ``x_bound`` for the scenario's own design."""
    return {"format": tune_store.FORMAT, "key": tune_store.tune_key(scenario, options),
            "options": options,
            "tune": {"theorem": "thm2", "scenario": scenario.name, "rows": [],
                     "summary": {"certificate": {"x_bound": x_bound}}},
            "tuned_toml": scenario_to_toml(scenario)}


@pytest.mark.fast
def test_key_follows_scenario_options_and_sources(paper_scenario, monkeypatch):
    key = tune_store.tune_key(paper_scenario, SMALL)
    assert key == tune_store.tune_key(paper_scenario, dict(SMALL))
    other = dataclasses.replace(paper_scenario, theorem2=dataclasses.replace(
        paper_scenario.theorem2, kappa2=paper_scenario.theorem2.kappa2 * 2))
    assert tune_store.tune_key(other, SMALL) != key
    assert tune_store.tune_key(paper_scenario, SMALL | {"budget": 4}) != key
    monkeypatch.setattr(tune_store, "TUNE_SOURCES", tune_store.TUNE_SOURCES[:-1])
    assert tune_store.tune_key(paper_scenario, SMALL) != key


def test_recheck_reproves_the_bound_and_refuses_a_wrong_one(paper_scenario):
    bound = _paper_thm2_bound(paper_scenario)
    data = _entry(paper_scenario, SMALL, bound)["tune"]
    assert tune_store.recheck(data, paper_scenario)["x_bound"] == pytest.approx(bound,
                                                                                 rel=1e-12)
    data["summary"]["certificate"]["x_bound"] = bound * (1 - 1e-7)
    with pytest.raises(ValueError, match="summary.certificate.x_bound"):
        tune_store.recheck(data, paper_scenario)


def test_entries_found_by_key_and_refused_when_wrong(paper_scenario, tmp_path, monkeypatch):
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    options = SMALL | {"seed": 99}        # no shipped entry has these options
    path = tmp_path / "tune" / f"{paper_scenario.name}-thm2.json"
    path.parent.mkdir()
    bound = _paper_thm2_bound(paper_scenario)
    good = json.dumps(_entry(paper_scenario, options, bound))
    path.write_text(good)
    found = tune_store.stored_tune(paper_scenario, options)
    assert found is not None and found.source == "cache"
    assert found.recheck["x_bound"] == pytest.approx(bound, rel=1e-12)
    for bad in (good[: len(good) // 2],                                    # cut off
                json.dumps(_entry(paper_scenario, SMALL, bound)),          # other key
                json.dumps(_entry(paper_scenario, options, bound * 0.99))):  # wrong bound
        path.write_text(bad)
        assert tune_store.stored_tune(paper_scenario, options) is None


def test_a_miss_runs_the_search_once(paper_scenario, tmp_path, monkeypatch):
    import flnn_sym.tune.search as tune_module

    short = dataclasses.replace(paper_scenario, simulation=dataclasses.replace(
        paper_scenario.simulation, t_final=2.0))
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    first = tune_store.cached_tune(short, dict(SMALL), log=lambda _line: None)
    assert first.source == "computed"
    assert (tmp_path / "tune" / f"{short.name}-thm2.json").is_file()

    def no_search(**_kwargs):
        raise AssertionError("the stored run was not reused")

    monkeypatch.setattr(tune_module, "tune", no_search)
    again = tune_store.cached_tune(short, dict(SMALL), log=lambda _line: None)
    assert again.source == "cache" and again.key == first.key
    assert again.recheck == first.recheck and again.tuned_toml == first.tuned_toml


def test_shipped_run_of_the_default_scenario_is_fresh(paper_scenario):
    """Fails when a module of TUNE_SOURCES, the default scenario or tune's defaults changed:
    then run ``python tools/ship.py tune`` and regenerate ``reports/``."""
    for options in tune_store.DEFAULT_OPTIONS.values():
        found = tune_store.stored_tune(paper_scenario, dict(options))
        assert found is not None and found.source == "shipped", (
            "flnn_sym/tune/tuned/ is stale: run `python tools/ship.py tune`")
