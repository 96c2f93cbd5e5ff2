"""Tests of flnn_sym/certify/eta_bound.py: the proved η of (23) holds at every sampled state, time
and disturbance (even far outside any box), a wrong η is caught by the same test, and the
periods behind the 't >= 0' claim are checked."""

import dataclasses

import numpy as np
import pytest
import sympy as sp

from flnn_sym.certify import eta_bound as eb
from flnn_sym.certify.samples import model_error_function
from flnn_sym.design.controller import controller_design
from flnn_sym.expressions import T
from flnn_sym.scenario import ParamRange, UncertaintyBox


@pytest.mark.fast
def test_common_period_is_checked():
    assert eb.common_period([sp.cos(T), -sp.sin(T)]) == 2 * sp.pi
    assert eb.common_period([sp.sin(sp.pi * T) ** 2, 2 * sp.cos(sp.pi * T / 2)]) in (4, 2 * 2)
    assert eb.common_period([T ** 2]) is None
    assert eb.common_period([sp.sin(T), sp.sin(sp.sqrt(2) * T)]) is None
    assert eb.common_period([sp.Integer(3)]) == 1


@pytest.mark.fast
def test_sup_over_time():
    s = eb.sup_over_time(sp.Abs(sp.sin(T) + sp.cos(T)), t_final=20.0, rtol=1e-6)
    assert s.domain == "t >= 0" and s.lower <= np.sqrt(2) <= s.upper <= np.sqrt(2) * (1 + 1e-5)
    growing = eb.sup_over_time(sp.Abs(T * sp.sin(T)), t_final=10.0, rtol=1e-6)
    assert growing.domain == "[0, T]" and growing.upper >= 7.9


def _max_excess(scenario, eta, rng, *, arms, n=4000, radius=60.0):
    """max over random (t, x, arm, d) of ‖f‖ − η(‖x‖); x up to ``radius`` in norm."""
    design = controller_design(scenario, c0=1.0, m=1.0)      # f does not depend on c0, m
    fn = model_error_function(scenario.flnn, scenario.trajectory).map(n)
    t = rng.uniform(0, 200, n)
    direction = rng.normal(size=(4, n))
    x = direction / np.linalg.norm(direction, axis=0) * rng.uniform(0, radius, n) ** 1.0
    x[:, : n // 4] *= 0.02                                    # and many small states
    if arms == "true":
        p = np.tile(np.asarray(scenario.robot_true.vector(), dtype=float)[:, None], (1, n))
    else:
        lo, hi = scenario.uncertainty.lower(), scenario.uncertainty.upper()
        p = rng.uniform(lo[:, None], hi[:, None], (lo.size, n))
    d = rng.choice([0.0, 1.0], size=(2, n))
    f, _ = fn(t.reshape(1, -1), x, p, d, np.asarray(design.constants()).reshape(-1, 1))
    norm_f = np.linalg.norm(np.array(f), axis=0)
    r = np.linalg.norm(x, axis=0)
    return float(np.max(norm_f - (eta[0] + eta[1] * r + eta[2] * r**2)))


@pytest.fixture(scope="module")
def true_arm_eta(paper_scenario):
    return eb.prove_eta(paper_scenario, arms="true")


def test_true_arm_eta_holds_everywhere_and_wrong_ones_fail(paper_scenario, true_arm_eta, rng):
    assert true_arm_eta.domain == "t >= 0" and true_arm_eta.arms == "true"
    assert _max_excess(paper_scenario, true_arm_eta.eta, rng, arms="true") <= 0
    # the same test rejects a η that is too small (it can fail): the constant term halved,
    # the quadratic term cut to a tenth (‖f‖ grows like ‖x‖² through the Coriolis term)
    for scale in (np.array([0.5, 1.0, 1.0]), np.array([1.0, 1.0, 0.1]), np.full(3, 0.6)):
        assert _max_excess(paper_scenario, true_arm_eta.eta * scale, rng, arms="true") > 0


def test_box_eta_on_a_small_box(paper_scenario, rng):
    box = UncertaintyBox(**{**{f.name: getattr(paper_scenario.uncertainty, f.name)
                               for f in dataclasses.fields(UncertaintyBox)},
                            "m1": ParamRange(lo=0.75, hi=0.85), "m2": ParamRange(lo=2.2, hi=2.4)})
    scenario = dataclasses.replace(paper_scenario, uncertainty=box)
    eta = eb.prove_eta(scenario, arms="box", max_boxes=300)    # sound at any budget
    assert eta.arms == "box"
    assert _max_excess(scenario, eta.eta, rng, arms="box") <= 0
    true_only = eb.prove_eta(scenario, arms="true")
    assert np.all(true_only.eta <= eta.eta + 1e-12)          # the box contains the true arm


@pytest.mark.fast
def test_arms_is_validated(paper_scenario):
    with pytest.raises(ValueError, match="arms"):
        eb.prove_eta(paper_scenario, arms="all")
