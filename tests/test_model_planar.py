"""Tests of flnn_sym/model/planar.py, the planar n-link arm from link parameters.

Witnesses independent of the derivation: the paper's two-link arm (flnn_sym/dynamics.py),
the pendulum written out by hand, and Pinocchio, the field's reference rigid-body library,
with the chain built through its model API. Every symbolic check is shown to fail on a
deliberately wrong model, and every rule of a link on a bad value.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp
from tolerances import NUMERIC_ATOL, NUMERIC_RTOL, PLANAR_PINOCCHIO_ATOL, PLANAR_PINOCCHIO_RTOL

from flnn_sym.derivation.document import to_html
from flnn_sym.derivation.planar_document import planar_stage
from flnn_sym.model.base import ModelError, RobotModel
from flnn_sym.model.paper import alpha_map, derived_model, model_functions, robot_symbols
from flnn_sym.model.planar import (
    MAX_LINKS,
    PLANAR3,
    PLANAR3_GRAVITY,
    PlanarLink,
    planar3_model,
    planar_dynamics,
    planar_links,
    planar_model,
    planar_param_names,
    planar_parameters,
    planar_regressor,
    planar_symbols,
)
from flnn_sym.model.planar_checks import check_planar
from flnn_sym.scenario import PARAM_NAMES, RobotParams

CHECK_IDS = {
    "planar.energies", "planar.euler_lagrange", "planar.M_symmetric", "planar.skew_symmetry",
    "planar.H_definition", "planar.regressor", "planar.M_positive_definite",
}
"""The checks of every n; n = 2 adds planar.paper_arm."""

N_PINOCCHIO_STATES = 100
"""Seeded random states per random three-link arm in the Pinocchio comparison."""


def failed_ids(checks) -> set[str]:
    return {c.id for c in checks if not c.passed}


def random_links(rng, n) -> tuple[PlanarLink, ...]:
    """A random arm: distributed masses, l_c anywhere on the link, I ≥ 0 (some exactly 0)."""
    links = []
    for _ in range(n):
        length = rng.uniform(0.2, 1.5)
        inertia = 0.0 if rng.uniform() < 0.3 else rng.uniform(0.0, 0.5)
        links.append(PlanarLink(m=rng.uniform(0.1, 5.0), l=length,
                                lc=length * rng.uniform(0.05, 1.0), I=inertia))
    return tuple(links)


def params_of(links, g) -> np.ndarray:
    return np.array([v for link in links for v in link.values()] + [g])


@pytest.fixture(scope="module")
def three():
    """(symbols, derived model) of three links."""
    return planar_dynamics(3)


# --------------------------------------------------------------------------- the checks
@pytest.mark.parametrize("n", [pytest.param(1, marks=pytest.mark.fast), 3])
def test_all_checks_pass(n):
    sym, dyn = planar_dynamics(n)
    checks = check_planar(sym, dyn)
    assert {c.id for c in checks} == CHECK_IDS
    assert failed_ids(checks) == set(), [c.detail for c in checks if not c.passed]
    for c in checks:
        assert c.method == "symbolic"
        assert c.kind == ("inequality" if c.id == "planar.M_positive_definite" else "identity")


@pytest.mark.slow
def test_two_links_are_the_paper_arm():
    """n = 2: the check passes, and the model equals build_dynamics entry by entry."""
    sym, dyn = planar_dynamics(2)
    checks = check_planar(sym, dyn)
    assert {c.id for c in checks} == CHECK_IDS | {"planar.paper_arm"}
    assert failed_ids(checks) == set()
    paper_sym, paper = derived_model()
    assert sym.q == paper_sym.q and sym.dq == paper_sym.dq
    assert set(sym.params) == set(paper_sym.params)
    for name in "MCG":
        difference = getattr(dyn, name) - getattr(paper, name)
        assert difference.applyfunc(sp.expand) == sp.zeros(*difference.shape), name


def test_two_link_base_parameters_give_the_papers_alpha():
    """α₁ = J̄₁ + J̄₂, α₂ = α₃ = J̄₂, α₄ = l₁ s̄₂, α₅ = s̄₁, α₆ = s̄₂ (docs/paper.md's α map)."""
    sym, _ = planar_dynamics(2)
    theta = planar_parameters(sym)
    J1, s1, J2, s2 = (theta[t] for t in sym.theta)
    alpha = list(alpha_map(robot_symbols()).values())
    ours = [J1 + J2, J2, J2, sym.l[0] * s2, s1, s2]
    assert [sp.expand(a - b) for a, b in zip(alpha, ours, strict=True)] == [0] * 6


@pytest.mark.fast
def test_one_link_is_the_pendulum():
    """A pendulum by hand: (I + m l_c²) q̈ + m g l_c cos q = τ, no Coriolis term."""
    sym, dyn = planar_dynamics(1)
    m, lc, inertia = sp.Symbol("m1", positive=True), sp.Symbol("lc1", nonnegative=True), \
        sp.Symbol("I1", nonnegative=True)
    g, q = sp.Symbol("g", positive=True), sp.Symbol("q1", real=True)
    assert sp.expand(dyn.M[0, 0] - (inertia + m * lc**2)) == 0
    assert dyn.C == sp.zeros(1, 1)
    assert sp.expand(dyn.G[0] - m * g * lc * sp.cos(q)) == 0
    model = planar_model([PlanarLink(m=2.0, l=1.5, lc=0.6, I=0.3)], g=9.81)
    for angle in (-2.0, 0.0, 0.7, 3.0):
        p = model.default_params
        assert model.functions.M([angle], p).full()[0, 0] == pytest.approx(0.3 + 2.0 * 0.36,
                                                                           rel=NUMERIC_RTOL)
        assert model.functions.G([angle], p).full()[0, 0] == pytest.approx(
            2.0 * 9.81 * 0.6 * math.cos(angle), rel=NUMERIC_RTOL, abs=NUMERIC_ATOL)
        assert model.functions.C([angle], [1.3], p).full()[0, 0] == 0.0


def _with(dyn, **fields):
    out = dataclasses.replace(dyn, **fields)
    if "C" in fields or "G" in fields:
        out = dataclasses.replace(out, H=(out.C * _dq(dyn) + out.G).applyfunc(sp.expand))
    return out


def _dq(dyn):
    return planar_symbols(dyn.M.shape[0]).dq


def _wrong_models(sym, dyn):
    """label -> (model under test, the checks that must fail)."""
    n = sym.n
    unit = sp.zeros(n, n)
    unit[0, 1] = 1
    last = n - 1
    w = sp.Matrix([[1] * n])
    point_on_axis = {sym.lc[last]: 0, sym.I[last]: 0}
    moved = list(dyn.centres)
    moved[0] = sym.lc[0] * sp.Matrix([sp.cos(sym.q[0] + sym.q[1]), sp.sin(sym.q[0] + sym.q[1])])
    return {
        # C with its sign flipped, H kept consistent: still linear in θ.
        "C_sign_flipped": (_with(dyn, C=-dyn.C),
                           {"planar.euler_lagrange", "planar.skew_symmetry"}),
        # The same with H left as derived.
        "C_sign_flipped_H_stale": (dataclasses.replace(dyn, C=-dyn.C),
                                   {"planar.euler_lagrange", "planar.skew_symmetry",
                                    "planar.H_definition"}),
        # The ½ of the Christoffel symbols dropped.
        "C_christoffel_half_dropped": (_with(dyn, C=2 * dyn.C),
                                       {"planar.euler_lagrange", "planar.skew_symmetry"}),
        # Gravity with its sign flipped: only Euler-Lagrange sees it.
        "G_sign_flipped": (_with(dyn, G=-dyn.G), {"planar.euler_lagrange"}),
        # H with the gravity sign flipped, C and G right.
        "H_wrong": (dataclasses.replace(dyn, H=(dyn.C * sym.dq - dyn.G).applyfunc(sp.expand)),
                    {"planar.H_definition"}),
        # M made non-symmetric by a term m₂ l_c2²: not linear in θ either.
        "M_not_symmetric": (dataclasses.replace(dyn, M=dyn.M + sym.m[1] * sym.lc[1] ** 2 * unit),
                            {"planar.euler_lagrange", "planar.M_symmetric", "planar.regressor",
                             "planar.M_positive_definite"}),
        # M without the tip link's rotational inertia: no longer the Gram matrix of the arm,
        # and I_n alone is no combination of θ (J̄_n = I_n + m_n l_cn²).
        "M_missing_inertia": (dataclasses.replace(dyn, M=dyn.M - sym.I[last] * w.T * w),
                              {"planar.euler_lagrange", "planar.regressor",
                               "planar.M_positive_definite"}),
        # Kinetic energy without the coupling of links 1 and 2.
        "kinetic_energy_wrong": (dataclasses.replace(
            dyn, kinetic=dyn.kinetic.subs(sp.cos(sym.q[1]), 0)),
            {"planar.energies", "planar.euler_lagrange"}),
        "potential_energy_wrong": (dataclasses.replace(dyn, potential=-dyn.potential),
                                   {"planar.energies", "planar.euler_lagrange"}),
        # Gravity of the tip link with m_n squared, H consistent: not linear in θ.
        "not_linear_in_theta": (_with(dyn, G=dyn.G.subs(sym.m[last], sym.m[last] ** 2)),
                                {"planar.euler_lagrange", "planar.regressor"}),
        # A gravity term that is no trigonometric polynomial (tanh q₁), H consistent: the
        # checks leave the polynomial ring for SymPy's general expressions, and still fail.
        "G_not_trigonometric": (_with(dyn, G=dyn.G + sp.Matrix(
            [sym.m[0] * sym.g * sp.tanh(sym.q[0])] + [0] * (n - 1))),
            {"planar.euler_lagrange", "planar.regressor"}),
        # The arm with its tip link a massless point on its joint axis (l_c = I = 0): M, C, G
        # agree with each other and with Euler-Lagrange, but M is singular; the energies no
        # longer contain the link's I, and M ≻ 0 fails (joint n moves no mass).
        "tip_link_point_on_axis": (dataclasses.replace(
            dyn, centres=tuple(r.xreplace(point_on_axis) for r in dyn.centres),
            **{f: getattr(dyn, f).xreplace(point_on_axis)
               for f in ("kinetic", "potential", "M", "C", "G", "H")}),
            {"planar.energies", "planar.M_positive_definite"}),
        # Link 1's centre of mass turned by joint 2: the energies are no longer the arm's.
        "centre_moved_by_a_later_joint": (dataclasses.replace(dyn, centres=tuple(moved)),
                                          {"planar.energies", "planar.M_positive_definite"}),
    }


WRONG_MODEL_LABELS = [
    "C_sign_flipped", "C_sign_flipped_H_stale", "C_christoffel_half_dropped", "G_sign_flipped",
    "H_wrong", "G_not_trigonometric", "M_not_symmetric", "M_missing_inertia",
    "kinetic_energy_wrong", "potential_energy_wrong", "not_linear_in_theta",
    "tip_link_point_on_axis", "centre_moved_by_a_later_joint",
]


@pytest.mark.fast
@pytest.mark.parametrize("label", WRONG_MODEL_LABELS)
def test_each_check_fails_on_a_wrong_model(three, label):
    """Exactly the checks that can see the error fail, and no other."""
    sym, dyn = three
    wrong, expected = _wrong_models(sym, dyn)[label]
    checks = check_planar(sym, wrong)
    assert failed_ids(checks) == expected
    for c in checks:
        assert ("does not" in c.detail or "depends on" in c.detail
                or "moves" in c.detail) == (not c.passed), c.detail


def test_every_check_is_shown_to_fail(three):
    sym, dyn = three
    cases = _wrong_models(sym, dyn)
    assert sorted(cases) == sorted(WRONG_MODEL_LABELS)
    assert set().union(*(expected for _, expected in cases.values())) == CHECK_IDS


def test_positive_definiteness_names_its_reason(three):
    sym, dyn = three
    cases = _wrong_models(sym, dyn)
    detail = {c.id: c.detail for c in check_planar(sym, cases["centre_moved_by_a_later_joint"][0])}
    assert "a joint moves the centre of mass of a link before it" in \
        detail["planar.M_positive_definite"]
    detail = {c.id: c.detail for c in check_planar(sym, cases["tip_link_point_on_axis"][0])}
    assert "at speed l_ci" in detail["planar.M_positive_definite"]


def test_paper_arm_check_fails_on_another_arm():
    """n = 2 with the centre of mass of link 2 at its tip (l_c2 → l₂ everywhere): a consistent
    arm, but not the paper's general one."""
    sym, dyn = planar_dynamics(2)
    tip = {sym.lc[1]: sym.l[1]}
    wrong = dataclasses.replace(dyn, centres=tuple(r.xreplace(tip) for r in dyn.centres),
                                **{f: getattr(dyn, f).xreplace(tip)
                                   for f in ("kinetic", "potential", "M", "C", "G", "H")})
    assert failed_ids(check_planar(sym, wrong)) == {"planar.paper_arm", "planar.regressor",
                                                    "planar.M_positive_definite"}


@pytest.mark.fast
def test_regressor_is_free_of_inertial_parameters(three):
    sym, dyn = three
    Y = planar_regressor(sym, dyn)
    assert Y.shape == (3, 6)
    assert not Y.free_symbols & (set(sym.m) | set(sym.lc) | set(sym.I) | set(sym.theta))


def test_regressor_columns_are_independent(three, rng):
    """θ is a base set: Y stacked at 8 random states has rank 2n (no column is redundant)."""
    sym, dyn = three
    Y = sp.lambdify((sym.q, sym.dq, sym.ddq, sym.l, sym.g), planar_regressor(sym, dyn), "numpy")
    rows = [np.asarray(Y(*rng.uniform(-2, 2, (3, 3)), (1.0, 0.8, 0.6), 9.81), dtype=float)
            for _ in range(8)]
    singular = np.linalg.svd(np.vstack(rows), compute_uv=False)
    assert singular[-1] > 1e-3 * singular[0]


# --------------------------------------------------------------------------- derivation
@pytest.mark.fast
def test_derivation_is_cached_and_pure(three):
    assert planar_dynamics(3) is three
    from flnn_sym.model.planar import build_planar_dynamics
    again = build_planar_dynamics(planar_symbols(3))
    assert again.M == three[1].M and again.C == three[1].C and again.G == three[1].G


@pytest.mark.fast
@pytest.mark.parametrize("n", [0, 7, 2.0, True, "3"])
def test_bad_link_count(n):
    with pytest.raises(ModelError, match="number of links must be an integer from 1 to 6"):
        planar_symbols(n)


# --------------------------------------------------------------------------- link rules
BAD_LINKS = [
    ({"m": 0.0}, "link 2: m must lie in"),
    ({"m": -1.0}, "link 2: m must lie in"),
    ({"m": 1e300}, "link 2: m must lie in"),
    ({"m": float("nan")}, "link 2: m must be finite"),
    ({"m": float("inf")}, "link 2: m must be finite"),
    ({"m": "1"}, "link 2: m must be a number"),
    ({"m": True}, "link 2: m must be a number"),
    ({"l": 0.0}, "link 2: l must lie in"),
    ({"l": 1e308}, "link 2: l must lie in"),
    ({"lc": 1.2}, r"link 2: lc must lie in \[0, l\] = \[0, 1\]"),
    ({"lc": -0.1}, "link 2: lc must lie in"),
    ({"I": -1e-9}, "link 2: I must lie in"),
    ({"I": 1e300}, "link 2: I must lie in"),
    ({"I": float("-inf")}, "link 2: I must be finite"),
    ({"lc": 0.0, "I": 0.0}, "link 2: I must be > 0 when lc = 0"),
]


@pytest.mark.fast
@pytest.mark.parametrize("change, message", BAD_LINKS)
def test_bad_links_are_rejected_naming_link_and_field(change, message):
    rows = [{"m": 1.0, "l": 1.0, "lc": 0.5, "I": 0.0}, {"m": 1.0, "l": 1.0, "lc": 0.5, "I": 0.0}]
    rows[1].update(change)
    for entry in (planar_links, planar_model, planar_stage):
        with pytest.raises(ModelError, match=message) as info:
            entry(rows)
        assert "\n" not in str(info.value)
    with pytest.raises(ModelError, match=message.replace("link 2: ", "planar link: ")):
        PlanarLink(**{"m": 1.0, "l": 1.0, "lc": 0.5, "I": 0.0, **change})


@pytest.mark.fast
@pytest.mark.parametrize("rows, message", [
    ([], "links must have 1 to 6 entries, got 0"),
    ([PLANAR3[0]] * 7, "links must have 1 to 6 entries, got 7"),
    ({"m": 1.0}, "links must be a list"),
    ("m=1", "links must be a list"),
    ([PLANAR3[0], 3.0], "link 2: must be a table with keys m, l, lc, I"),
    ([{"m": 1.0, "l": 1.0, "lc": 0.5}], "link 1: I is missing"),
    ([{"m": 1.0, "l": 1.0, "lc": 0.5, "I": 0.0, "mass": 2}], "link 1: unknown field 'mass'"),
])
def test_bad_link_lists(rows, message):
    with pytest.raises(ModelError, match=message):
        planar_model(rows)


@pytest.mark.fast
@pytest.mark.parametrize("g, message", [
    (-1.0, "g must lie in"), (1e300, "g must lie in"), (float("nan"), "g must be finite"),
    ("9.81", "g must be a number"),
])
def test_bad_gravity(g, message):
    with pytest.raises(ModelError, match=f"planar arm: {message}"):
        planar_model(PLANAR3, g=g)


@pytest.mark.fast
@pytest.mark.parametrize("name", ["", "3arm", "arm-3", "a" * 41, 3])
def test_bad_name(name):
    with pytest.raises(ModelError, match="planar arm: name must be"):
        planar_model(PLANAR3, name=name)


@pytest.mark.fast
def test_edge_links_are_accepted():
    """The ends of each rule: l_c = 0 with I > 0, l_c = l, I = 0, g = 0 (a horizontal arm)."""
    model = planar_model([PlanarLink(m=1e-6, l=1e-4, lc=0.0, I=1e-12),
                          PlanarLink(m=1e4, l=100.0, lc=100.0, I=0.0)], g=0.0)
    assert model.n == 2
    assert model.functions.G([0.3, 0.2], model.default_params).full().tolist() == [[0.0], [0.0]]


# --------------------------------------------------------------------------- numeric model
@pytest.mark.fast
def test_planar3_model():
    model = planar3_model()
    assert isinstance(model, RobotModel)
    assert model.name == "planar3" and model.n == 3
    assert model.joints == ("joint1", "joint2", "joint3")
    assert model.joint_types == ("revolute",) * 3
    assert model.param_names == ("m1", "l1", "lc1", "I1", "m2", "l2", "lc2", "I2",
                                 "m3", "l3", "lc3", "I3", "g")
    assert model.param_names == planar_param_names(3)
    assert model.default_params == (0.8, 1.0, 1.0, 0.0, 2.3, 1.0, 1.0, 0.0,
                                    0.5, 0.5, 0.5, 0.0, 9.8)
    assert PLANAR3_GRAVITY == 9.8
    assert model.configuration == (1, 2)
    assert "planar 3-link" in model.source and "\n" not in model.source
    assert model.functions.M.name() == "flnn_planar3_M"
    assert model.functions.forward.name_in() == ["q", "dq", "tau", "tau_d", "p"]
    assert model.params(model.default_params).shape == (13,)


@pytest.mark.fast
def test_model_functions_agree_with_sympy(three, rng):
    sym, dyn = three
    args = (sym.q, sym.dq, sym.params)
    exact = {name: sp.lambdify(args, getattr(dyn, name), "numpy") for name in "MCGH"}
    model = planar_model(random_links(rng, 3))
    for _ in range(50):
        links = random_links(rng, 3)
        p = params_of(links, rng.uniform(0.0, 10.0))
        q, dq = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-3.0, 3.0, 3)
        for name in "MCGH":
            fn = getattr(model.functions, name)
            ours = fn(q, p) if name in "MG" else fn(q, dq, p)
            np.testing.assert_allclose(ours.full(), np.asarray(exact[name](q, dq, p), float),
                                       rtol=NUMERIC_RTOL, atol=NUMERIC_ATOL, err_msg=name)


@pytest.mark.slow
def test_two_link_model_equals_the_papers_functions(rng):
    """planar_model of two links against flnn_sym.dynamics.model_functions (its p order)."""
    paper = model_functions()
    for _ in range(50):
        values = RobotParams(m1=rng.uniform(0.1, 3), m2=rng.uniform(0.1, 3), l1=1.1, l2=0.9,
                             lc1=0.4, lc2=0.9, I1=rng.uniform(0, 0.2), I2=0.05, g=9.8)
        links = [PlanarLink(values.m1, values.l1, values.lc1, values.I1),
                 PlanarLink(values.m2, values.l2, values.lc2, values.I2)]
        model = planar_model(links, g=values.g)
        p, p_paper = model.default_params, values.vector()
        assert tuple(PARAM_NAMES) == ("m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2", "g")
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        for ours, theirs in ((model.functions.M(q, p), paper.M(q, p_paper)),
                             (model.functions.C(q, dq, p), paper.C(q, dq, p_paper)),
                             (model.functions.G(q, p), paper.G(q, p_paper))):
            np.testing.assert_allclose(ours.full(), theirs.full(), rtol=NUMERIC_RTOL,
                                       atol=NUMERIC_ATOL)


@pytest.mark.fast
@pytest.mark.parametrize("n", [1, 2, 3])
def test_inverse_times_M_is_identity(n, rng):
    model = planar_model(random_links(rng, n))
    for _ in range(100):
        p = params_of(random_links(rng, n), 9.81)
        q = rng.uniform(-np.pi, np.pi, n)
        M = model.functions.M(q, p).full()
        product = model.functions.M_inv(q, p).full() @ M
        np.testing.assert_allclose(product, np.eye(n), rtol=0, atol=1e3 * np.finfo(float).eps
                                   * np.linalg.cond(M))
        tau, tau_d, dq = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
        ddq = model.functions.forward(q, dq, tau, tau_d, p).full().ravel()
        H = model.functions.H(q, dq, p).full().ravel()
        np.testing.assert_allclose(M @ ddq + H + tau_d, tau, rtol=NUMERIC_RTOL,
                                   atol=1e3 * np.finfo(float).eps * np.linalg.cond(M)
                                   * (1 + np.abs(tau).max() + np.abs(H).max()))


# --------------------------------------------------------------------------- Pinocchio
def pinocchio_chain(links, g) -> pin.Model:
    """A planar chain built with Pinocchio's model API: revolute joints about z, joint i + 1
    at l_i along link i's x axis, link i's centre of mass at l_ci on that axis with mass m_i
    and centroidal inertia I_i about z; gravity −g along y (q₁ from the horizontal)."""
    chain = pin.Model()
    parent, offset = 0, 0.0
    for i, link in enumerate(links, start=1):
        joint = chain.addJoint(parent, pin.JointModelRZ(),
                               pin.SE3(np.eye(3), np.array([offset, 0.0, 0.0])), f"joint{i}")
        chain.appendBodyToJoint(joint, pin.Inertia(link.m, np.array([link.lc, 0.0, 0.0]),
                                                   np.diag([0.0, 0.0, link.I])),
                                pin.SE3.Identity())
        parent, offset = joint, link.l
    chain.gravity = pin.Motion(np.array([0.0, -g, 0.0]), np.zeros(3))
    return chain


def _compare_with_pinocchio(model, links, g, rng, states):
    chain = pinocchio_chain(links, g)
    data = chain.createData()
    n = len(links)
    p = params_of(links, g)
    worst = 0.0
    for _ in range(states):
        q, dq = rng.uniform(-np.pi, np.pi, n), rng.uniform(-4.0, 4.0, n)
        M_pin = pin.crba(chain, data, q).copy()
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T  # crba fills the upper triangle only
        G_pin = pin.computeGeneralizedGravity(chain, data, q).copy()
        Cdq_pin = pin.nonLinearEffects(chain, data, q, dq).copy() - G_pin
        # Pinocchio's Coriolis matrix is the one of the Christoffel symbols too
        C_pin = pin.computeCoriolisMatrix(chain, data, q, dq).copy()
        C = model.functions.C(q, dq, p).full()
        ours = {"M": model.functions.M(q, p).full(), "C dq": C @ dq, "C": C,
                "G": model.functions.G(q, p).full().ravel()}
        for name, reference in (("M", M_pin), ("C dq", Cdq_pin), ("C", C_pin), ("G", G_pin)):
            np.testing.assert_allclose(ours[name], reference, rtol=PLANAR_PINOCCHIO_RTOL,
                                       atol=PLANAR_PINOCCHIO_ATOL, err_msg=name)
            worst = max(worst, float(np.max(np.abs(ours[name] - reference))))
    return worst


@pytest.mark.fast
def test_three_links_agree_with_pinocchio(rng):
    model = planar_model(PLANAR3)
    for links in (PLANAR3, *(random_links(rng, 3) for _ in range(5))):
        _compare_with_pinocchio(model, links, rng.uniform(1.0, 10.0), rng, N_PINOCCHIO_STATES)


@pytest.mark.fast
def test_pinocchio_sees_a_wrong_centre_of_mass(rng):
    """The comparison can fail: Pinocchio's chain with l_c3 off by 1 % does not agree."""
    links = random_links(rng, 3)
    model = planar_model(links)
    shifted = (*links[:2], dataclasses.replace(links[2], lc=links[2].lc * 0.99))
    chain = pinocchio_chain(shifted, 9.81)
    q = rng.uniform(-np.pi, np.pi, 3)
    M_pin = pin.crba(chain, chain.createData(), q)
    M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
    with pytest.raises(AssertionError):
        np.testing.assert_allclose(model.functions.M(q, params_of(links, 9.81)).full(), M_pin,
                                   rtol=PLANAR_PINOCCHIO_RTOL, atol=PLANAR_PINOCCHIO_ATOL)


@pytest.mark.slow
def test_six_links_agree_with_pinocchio(rng):
    links = random_links(rng, MAX_LINKS)
    _compare_with_pinocchio(planar_model(links), links, 9.81, rng, 50)


# --------------------------------------------------------------------------- document
@pytest.mark.fast
def test_stage_document(tmp_path: Path):
    result = planar_stage(PLANAR3, g=PLANAR3_GRAVITY)
    assert result.name == "planar3" and result.passed
    assert {c.id for c in result.checks} == CHECK_IDS
    md = result.markdown
    for text in ("## Inertia matrix", "M(q) = ", "C = ", "G(q) = ", r"\bar{J}_{3}",
                 "`planar.M_positive_definite` (passed)", "| 2 | 2.3 | 1 | 1 | 0 | 2.3 |"):
        assert text in md, text
    assert "<math" in to_html(list(result.blocks), title="planar3", base_dir=tmp_path)


@pytest.mark.slow
def test_stage_of_four_links_says_where_the_closed_forms_are():
    result = planar_stage(random_links(np.random.default_rng(4), 4))
    assert result.passed
    assert "not printed" in result.markdown and "planar_dynamics(4)" in result.markdown
    assert "M(q) = " not in result.markdown


@pytest.mark.fast
def test_a_parameter_vector_that_breaks_a_link_rule_is_refused():
    """RobotModel.params applies the planar link rules to a p (e.g. a corner of a box)."""
    model = planar3_model()
    p = np.array(model.default_params)
    assert np.array_equal(model.params(p), p)
    for index, value, words in ((2, 5.0, "link 1: lc"), (4, -1.0, "link 2: m"),
                                (len(p) - 1, -9.8, "g")):
        bad = p.copy()
        bad[index] = value
        with pytest.raises(ModelError, match=words):
            model.params(bad)
