"""Tests of flnn_sym/verify/montecarlo.py: per-run draws, the Monte Carlo summary, the same
results in-process, on a local pool and on Dask."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flnn_sym import verify as V


@pytest.mark.fast
def test_draws_are_per_run_and_in_range(paper_scenario):
    a = V.draw_runs(paper_scenario, 8, 5)
    b = V.draw_runs(paper_scenario, 3, 5)
    for x, y in zip(a, b, strict=False):       # run i does not depend on the number of runs
        assert np.array_equal(x.e0, y.e0) and np.array_equal(x.p, y.p)
    cfg = paper_scenario.verify
    for spec in a:
        assert all(iv.contains(v) for iv, v in zip(cfg.initial_e, spec.e0, strict=True))
        assert all(iv.contains(v) for iv, v in zip(cfg.disturbance, spec.d, strict=True))
        assert paper_scenario.uncertainty.contains(
            type(paper_scenario.robot_true).from_vector(spec.p))


@pytest.fixture(scope="module")
def small_scenario(paper_scenario):
    """The default scenario with 4096 Sobol points per scale of S (the Monte Carlo tests)."""
    return dataclasses.replace(paper_scenario, verify=dataclasses.replace(
        paper_scenario.verify, samples=4096))


@pytest.fixture(scope="module")
def monte_carlo_serial(small_scenario, paper_bounds):
    return V.verify(scenario=small_scenario, controllers=("thm1",), monte_carlo=8, seed=3,
                    workers=1, tighten=False, prove_eps=False, log=lambda *_: None)


def _without_wall(data: dict) -> dict:
    return {k: v for k, v in data.items() if k != "wall_times_s"}


def test_monte_carlo_has_no_violation(monte_carlo_serial):
    mc = monte_carlo_serial.data["controllers"]["thm1"]["monte_carlo"]
    assert mc["runs"] == 8 and mc["failed_runs"] == []
    paper = mc["paper"]
    assert all(n == 0 for n in paper["violations"].values()), paper["violations"]
    # closure fails in every run, and it is proved that no certificate of the form closes
    assert paper["not_certifiable"]["closure"] == 8 and paper["inconclusive"]["closure"] == 0
    assert 1 < paper["tightness_ratio"]["min"] <= paper["tightness_ratio"]["max"]
    # Theorem 1's W is fitted on samples of S that none of the 9 runs contributed to: the
    # checks of ε along the runs use held-out states
    assert monte_carlo_serial.data["controllers"]["thm1"]["sample_set"]["run"] == 0
    summary = monte_carlo_serial.controller("thm1").monte_carlo
    assert summary.labels == ("paper",) and len(summary.records) == 8
    assert summary.summary_lines("thm1") == [
        f"verify: thm1 [paper] Monte Carlo: 8 runs, violations none, tightness ratio median "
        f"{paper['tightness_ratio']['median']:.3g}"]


@pytest.mark.slow
def test_monte_carlo_same_results_on_a_pool_and_on_dask(small_scenario, monte_carlo_serial):
    from distributed import LocalCluster

    pool = V.verify(scenario=small_scenario, controllers=("thm1",), monte_carlo=8, seed=3,
                    workers=2, tighten=False, prove_eps=False, log=lambda *_: None)
    assert _without_wall(pool.data) == _without_wall(monte_carlo_serial.data)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        dask = V.verify(scenario=small_scenario, controllers=("thm1",), monte_carlo=8,
                        seed=3, scheduler=cluster.scheduler_address, tighten=False,
                        prove_eps=False,
                        log=lambda *_: None)
    assert _without_wall(dask.data) == _without_wall(monte_carlo_serial.data)
