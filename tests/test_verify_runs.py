"""Tests of flnn_sym/verify/runs.py and chain.py: the closed loop as a value, the shared
integrator (verify's runs are simulate's), the chain cached by value."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from tolerances import INTEGRATE_MATCH_RTOL
from verify_helpers import pieces

import flnn_sym
from flnn_sym import verify as V
from flnn_sym.simulation.closed_loop import closed_loop_integrator
from flnn_sym.simulation.simulate import simulate


@pytest.fixture(scope="module")
def base(paper_scenario, paper_bounds):
    """Design, S, the paper certificates, the loops and default runs."""
    return pieces(paper_scenario)


@pytest.mark.fast
def test_a_closed_loop_is_a_value(paper_scenario):
    sc = paper_scenario
    a = V.closed_loop("thm1", sc.flnn, sc.trajectory)
    assert a == V.closed_loop(V.Theorem.THM1, sc.flnn, sc.trajectory)
    assert hash(a) == hash(V.closed_loop("thm1", sc.flnn, sc.trajectory))
    assert V.closed_loop("thm1", sc.flnn, sc.trajectory, flip_weight_sign=True) != a


def test_the_weight_sign_fault_is_its_own_loop(paper_scenario):
    sc = paper_scenario
    a = V.closed_loop("thm1", sc.flnn, sc.trajectory)
    flipped = V.closed_loop("thm1", sc.flnn, sc.trajectory, flip_weight_sign=True)
    assert flipped.rhs.name() == "flnn_thm1_rhs_weight_sign_flipped"
    assert a.rhs.name() == "flnn_thm1_rhs" and a.neurons == flipped.neurons
    assert flipped.outputs is a.outputs and flipped.rhs is not a.rhs


def test_integrate_reproduces_simulate(paper_scenario, base):
    run = base["thm1"]["run"]
    ref = simulate(scenario=paper_scenario, controller="thm1", design=base["design"],
                   backend="cvodes")
    assert np.allclose(run.s, ref.s, rtol=INTEGRATE_MATCH_RTOL, atol=0)
    assert np.array_equal(run.s, ref.s)       # one integrator builder: the same numbers


def test_the_integrator_is_built_once_per_value(paper_scenario, base):
    """A second run of the same loop, design and spec reuses the integrator of the first (built
    here, so that the test does not depend on what other tests left in the cache)."""
    sc, design = paper_scenario, base["design"]
    V.integrate(fn=V.closed_loop("thm1", sc.flnn, sc.trajectory), scenario=sc, design=design,
                spec=V.default_spec(sc))
    before = closed_loop_integrator.cache_info()
    V.integrate(fn=V.closed_loop("thm1", sc.flnn, sc.trajectory), scenario=sc, design=design,
                spec=V.default_spec(sc))
    after = closed_loop_integrator.cache_info()
    assert after.misses == before.misses and after.hits == before.hits + 1


def test_the_chain_is_cached_by_value(paper_scenario, base):
    sc, design, cert = paper_scenario, base["design"], base["cert"]["thm1"]
    fn = base["thm1"]["fn"]
    kw = {"rtol": sc.simulation.rtol, "atol": sc.simulation.atol}
    chain = V.chain_function(fn, cert, design, **kw)
    same = V.chain_function(V.closed_loop("thm1", sc.flnn, sc.trajectory),
                            dataclasses.replace(cert), design, **kw)
    assert same is chain
    other = V.chain_function(fn, dataclasses.replace(cert, delta=2 * cert.delta), design, **kw)
    assert other is not chain
    assert chain.name() == "flnn_verify_chain_thm1"
    flnn_sym.clear_caches()
    rebuilt = V.chain_function(fn, cert, design, **kw)
    assert rebuilt is not chain and rebuilt.name_out() == chain.name_out()
