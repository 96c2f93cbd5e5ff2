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
    # dashboard_address=None still binds the fixed port 8787 in this Dask version; ":0"
    # picks a free one (the scheduler's own port is free by default), so no run depends on
    # which ports the machine has taken
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster:
        dask = V.verify(scenario=small_scenario, controllers=("thm1",), monte_carlo=8,
                        seed=3, scheduler=cluster.scheduler_address, tighten=False,
                        prove_eps=False,
                        log=lambda *_: None)
    assert _without_wall(dask.data) == _without_wall(monte_carlo_serial.data)


# --------------------------------------------------------------------------- the scheduler
@pytest.fixture
def silent_port():
    """A TCP port where something accepts connections and never answers (not Dask)."""
    import socket

    server = socket.create_server(("127.0.0.1", 0))
    yield server.getsockname()[1]
    server.close()


def _closed_port() -> int:
    import socket

    with socket.create_server(("127.0.0.1", 0)) as server:
        return server.getsockname()[1]


@pytest.mark.fast
@pytest.mark.parametrize("address, rule", [
    ("", "must name a Dask scheduler"),
    ("  ", "must name a Dask scheduler"),
    ("notanaddress", "must be host:port or protocol://host:port"),
    ("tcp://10.0.0.5", "must be host:port or protocol://host:port"),
    ("tcp://10.0.0.5:99999", "a port in [1, 65535]"),
    ("bogus://10.0.0.5:8786", "must use a protocol of Dask"),
    ("tcp://host.invalid:8786", "must name a host that resolves"),
    ("tcp://a b:8786", "one word of printable characters"),
])
def test_a_bad_scheduler_address_is_refused_at_once(address, rule):
    from flnn_sym.verify.montecarlo import SchedulerError, check_scheduler

    with pytest.raises(SchedulerError) as info:
        check_scheduler(address, timeout=0.5)
    assert rule in str(info.value) and "\n" not in str(info.value)


@pytest.mark.fast
def test_a_port_where_no_dask_scheduler_answers_is_refused(silent_port):
    from flnn_sym.verify.montecarlo import SchedulerError, check_scheduler

    with pytest.raises(SchedulerError, match="cannot connect to 127.0.0.1"):
        check_scheduler(f"tcp://127.0.0.1:{_closed_port()}", timeout=0.5)
    with pytest.raises(SchedulerError, match="no Dask handshake with tcp://127.0.0.1"):
        check_scheduler(f"tcp://127.0.0.1:{silent_port}", timeout=0.5)


def test_a_running_scheduler_is_accepted_and_inproc_only_in_its_process():
    from distributed import LocalCluster

    from flnn_sym.verify.montecarlo import SchedulerError, check_scheduler

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=":0") as cluster:
        address = cluster.scheduler_address
        assert address.startswith("inproc://")
        assert check_scheduler(address, timeout=5) == address
        with pytest.raises(SchedulerError, match="reachable from another process"):
            check_scheduler(address, in_process=False)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      protocol="tcp://", dashboard_address=":0") as cluster:
        assert check_scheduler(cluster.scheduler_address, timeout=5)


@pytest.mark.fast
@pytest.mark.parametrize("scheduler", ["", " "])
def test_an_empty_scheduler_never_runs_locally(scheduler, paper_scenario):
    from flnn_sym.verify.montecarlo import Runner, SchedulerError

    with pytest.raises(SchedulerError):
        Runner(workers=1, scheduler=scheduler)
    with pytest.raises(SchedulerError):
        V.verify(scenario=paper_scenario, monte_carlo=2, scheduler=scheduler,
                 log=lambda *_: None)
