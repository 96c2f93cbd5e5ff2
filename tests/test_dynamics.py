"""Tests of flnn_sym/model/paper.py.

Three independent witnesses: the symbolic checks (each shown to fail on a deliberately wrong
model), the CasADi functions against the SymPy expressions, and Pinocchio, the field's
reference rigid-body library, at thousands of seeded random states.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp
from tolerances import NUMERIC_ATOL, NUMERIC_RTOL, PINOCCHIO_ATOL, PINOCCHIO_RTOL

from flnn_sym.model.paper import (
    build_dynamics,
    check_dynamics,
    derived_model,
    model_functions,
    printed_model,
    regressor,
    robot_symbols,
)
from flnn_sym.scenario import PARAM_NAMES, RobotParams

CHECK_IDS = {
    "dynamics.euler_lagrange", "dynamics.printed_M", "dynamics.printed_C",
    "dynamics.printed_G", "dynamics.M_symmetric", "dynamics.skew_symmetry",
    "dynamics.H_definition", "dynamics.regressor_printed", "dynamics.regressor_derived",
}

N_PINOCCHIO_STATES = 1000
"""Issue 2: the cross-check runs at >= 1000 seeded random states per parameter set."""

PARAMETER_SETS = {
    # SPEC's true arm: point masses at the link tips.
    "point_masses": RobotParams.reference(),
    # Distributed masses: centre of mass inside the link, centroidal inertia > 0.
    "uniform_rods": RobotParams(m1=1.3, m2=0.7, l1=0.9, l2=1.1, lc1=0.45, lc2=0.55,
                                I1=1.3 * 0.9**2 / 12, I2=0.7 * 1.1**2 / 12, g=9.81),
    "heavy_distal": RobotParams(m1=0.4, m2=5.0, l1=0.3, l2=1.7, lc1=0.1, lc2=1.2, I1=0.02,
                                I2=0.9, g=9.8),
    "centre_at_joint": RobotParams(m1=2.0, m2=1.0, l1=1.2, l2=0.8, lc1=0.0, lc2=0.05,
                                   I1=0.3, I2=0.01, g=1.62),
}


@pytest.fixture(scope="module")
def model():
    """(symbols, derived model, printed model)."""
    sym, dyn = derived_model()
    return sym, dyn, printed_model(sym)


def failed_ids(checks) -> set[str]:
    return {c.id for c in checks if not c.passed}


# --------------------------------------------------------------------------- symbolic checks
def test_all_checks_pass_on_the_derived_model(model):
    sym, dyn, printed = model
    checks = check_dynamics(sym, dyn, printed)
    assert {c.id for c in checks} == CHECK_IDS
    assert failed_ids(checks) == set(), [c.detail for c in checks if not c.passed]
    for c in checks:
        assert (c.kind, c.method) == ("identity", "symbolic")


def test_build_dynamics_is_a_pure_factory(model):
    sym, dyn, _ = model
    again = build_dynamics(robot_symbols())
    assert again.M == dyn.M and again.C == dyn.C and again.G == dyn.G


def test_regressor_is_free_of_alpha(model):
    sym, _, printed = model
    Y = regressor(sym, printed)
    assert Y.shape == (2, 6)
    assert not Y.free_symbols & set(sym.alpha)


def _h(sym):
    """h = m₂ l₁ l_c2 sin q₂, the Coriolis coefficient of the two-link arm."""
    return sym.param("m2") * sym.param("l1") * sym.param("lc2") * sp.sin(sym.q[1])


def _with_C(sym, dyn, C, *, consistent_H=True):
    H = C * sym.dq + dyn.G if consistent_H else dyn.H
    return dataclasses.replace(dyn, C=C, H=H)


def _wrong_models(sym, dyn, printed):
    """label -> (model under test, printed model, the check ids that must fail)."""
    C = dyn.C
    dropped_two = sp.Matrix([[C[0, 0], C[0, 1] + C[1, 0]], [C[1, 0], C[1, 1]]])
    m2, lc2 = sym.param("m2"), sym.param("lc2")
    M_nonsym = dyn.M + sp.Matrix([[0, m2 * lc2**2], [0, 0]])
    a = sym.alpha
    G_nonlinear = printed.G.subs(a[5], a[5] ** 2)
    M_printed_wrong = printed.M.copy()
    M_printed_wrong[0, 0] = a[0] + a[3] * sp.cos(sym.q[1])  # the factor 2 of 2α₄cos q₂ lost
    return {
        # C with its sign flipped; H kept consistent with it.
        "C_sign_flipped": (_with_C(sym, dyn, -C), printed,
                           {"dynamics.euler_lagrange", "dynamics.printed_C",
                            "dynamics.skew_symmetry", "dynamics.regressor_derived"}),
        # The same, but H left as derived: H = C q̇ + G no longer holds.
        "C_sign_flipped_H_stale": (_with_C(sym, dyn, -C, consistent_H=False), printed,
                                   {"dynamics.euler_lagrange", "dynamics.printed_C",
                                    "dynamics.skew_symmetry", "dynamics.H_definition"}),
        # The factor 2 of the Coriolis torque −2h q̇₁q̇₂ dropped: C₁₂ = −h q̇₂.
        "C_coriolis_factor_2_dropped": (_with_C(sym, dyn, dropped_two), printed,
                                        {"dynamics.euler_lagrange", "dynamics.printed_C",
                                         "dynamics.skew_symmetry",
                                         "dynamics.regressor_derived"}),
        # The ½ of the Christoffel symbols dropped: C doubled.
        "C_christoffel_half_dropped": (_with_C(sym, dyn, 2 * C), printed,
                                       {"dynamics.euler_lagrange", "dynamics.printed_C",
                                        "dynamics.skew_symmetry",
                                        "dynamics.regressor_derived"}),
        # The OCR's gravity, cos(q̇₁ + q̇₂): only the comparison with the paper can see it.
        "gravity_as_ocr": (dyn, printed_model(sym, gravity_as_ocr=True),
                           {"dynamics.printed_G", "dynamics.regressor_derived"}),
        # M made non-symmetric by a constant: Ṁ is unchanged, so skew symmetry still holds.
        "M_not_symmetric": (dataclasses.replace(dyn, M=M_nonsym), printed,
                            {"dynamics.euler_lagrange", "dynamics.printed_M",
                             "dynamics.M_symmetric", "dynamics.regressor_derived"}),
        # H with the sign of gravity flipped.
        "H_wrong": (dataclasses.replace(dyn, H=dyn.C * sym.dq - dyn.G), printed,
                    {"dynamics.H_definition", "dynamics.regressor_derived"}),
        # Kinetic energy without the coupling term: only Euler-Lagrange sees the energies.
        "kinetic_energy_wrong": (dataclasses.replace(
            dyn, kinetic=dyn.kinetic.subs(sp.cos(sym.q[1]), 0)), printed,
            {"dynamics.euler_lagrange"}),
        "potential_energy_wrong": (dataclasses.replace(dyn, potential=-dyn.potential), printed,
                                   {"dynamics.euler_lagrange"}),
        # A printed model that is not linear in α: α₆ squared in G.
        "printed_not_linear_in_alpha": (dyn, dataclasses.replace(
            printed, G=G_nonlinear, H=printed.C * sym.dq + G_nonlinear),
            {"dynamics.printed_G", "dynamics.regressor_printed", "dynamics.regressor_derived"}),
        # A printed M with a factor 2 lost.
        "printed_M_wrong": (dyn, dataclasses.replace(printed, M=M_printed_wrong),
                            {"dynamics.printed_M", "dynamics.regressor_derived"}),
    }


WRONG_MODEL_LABELS = [
    "C_sign_flipped", "C_sign_flipped_H_stale", "C_coriolis_factor_2_dropped",
    "C_christoffel_half_dropped", "gravity_as_ocr", "M_not_symmetric", "H_wrong",
    "kinetic_energy_wrong", "potential_energy_wrong", "printed_not_linear_in_alpha",
    "printed_M_wrong",
]


@pytest.mark.parametrize("label", WRONG_MODEL_LABELS)
def test_each_check_fails_on_a_wrong_model(model, label):
    """Exactly the checks that can see the error fail, and no other."""
    sym, dyn, printed = model
    wrong, wrong_printed, expected = _wrong_models(sym, dyn, printed)[label]
    assert failed_ids(check_dynamics(sym, wrong, wrong_printed)) == expected


def test_every_check_is_shown_to_fail(model):
    sym, dyn, printed = model
    cases = _wrong_models(sym, dyn, printed)
    assert sorted(cases) == sorted(WRONG_MODEL_LABELS)
    assert set().union(*(expected for _, _, expected in cases.values())) == CHECK_IDS


def test_ocr_gravity_really_depends_on_velocities(model):
    sym, _, _ = model
    G = printed_model(sym, gravity_as_ocr=True).G
    assert set(sym.dq) <= G.free_symbols
    assert not set(sym.dq) & printed_model(sym).G.free_symbols


# --------------------------------------------------------------------------- CasADi vs SymPy
def _random_params(rng, n):
    """Random arms: positive masses, lengths and g, l_ci in [0, l_i], I_i >= 0."""
    m = rng.uniform(0.1, 5.0, (n, 2))
    length = rng.uniform(0.2, 2.0, (n, 2))
    lc = length * rng.uniform(0.0, 1.0, (n, 2))
    inertia = rng.uniform(0.0, 1.0, (n, 2))
    g = rng.uniform(1.0, 10.0, (n, 1))
    return np.hstack([m, length, lc, inertia, g])  # PARAM_NAMES order


def test_param_order_of_random_params():
    assert PARAM_NAMES == ("m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2", "g")


def test_model_functions_agree_with_sympy(model, rng):
    sym, dyn, _ = model
    args = (sym.q, sym.dq, sym.params)
    exact = {name: sp.lambdify(args, getattr(dyn, name), "numpy") for name in "MCGH"}
    fns = model_functions()
    for p in _random_params(rng, 200):
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5.0, 5.0, 2)
        tau, tau_d = rng.normal(size=2) * 10, rng.normal(size=2)
        M = np.asarray(exact["M"](q, dq, p), dtype=float)
        values = {
            "M": (fns.M(q, p), M),
            "C": (fns.C(q, dq, p), exact["C"](q, dq, p)),
            "G": (fns.G(q, p), exact["G"](q, dq, p)),
            "H": (fns.H(q, dq, p), exact["H"](q, dq, p)),
            "M_inv": (fns.M_inv(q, p), np.linalg.inv(M)),
        }
        H = np.asarray(exact["H"](q, dq, p), dtype=float).ravel()
        values["forward"] = (fns.forward(q, dq, tau, tau_d, p), np.linalg.solve(M, tau - H - tau_d))
        for name, (ours, reference) in values.items():
            np.testing.assert_allclose(np.asarray(ours).reshape(np.shape(reference)),
                                       np.asarray(reference, dtype=float), rtol=NUMERIC_RTOL,
                                       atol=NUMERIC_ATOL, err_msg=name)


def test_model_function_names_and_io():
    fns = model_functions()
    assert fns.M.name() == "flnn_dynamics_M"
    assert fns.forward.name_in() == ["q", "dq", "tau", "tau_d", "p"]
    assert fns.forward.name_out() == ["ddq"]
    assert fns.M_inv.size_out(0) == (2, 2) and fns.G.size_out(0) == (2, 1)
    assert model_functions() is fns


# --------------------------------------------------------------------------- Pinocchio
def pinocchio_arm(p: RobotParams) -> pin.Model:
    """The planar two-link arm built directly in Pinocchio, without URDF.

    Two revolute joints about z; joint 2 sits at l₁ along link 1's x axis. Link i's centre
    of mass is at l_ci along its own x axis, with mass m_i and centroidal inertia I_i about z
    (the other axes do not enter planar motion). Gravity is −g along y, so q₁ is measured
    from the x axis (the horizontal).
    """
    arm = pin.Model()
    joint1 = arm.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "joint1")
    arm.appendBodyToJoint(joint1, pin.Inertia(p.m1, np.array([p.lc1, 0.0, 0.0]),
                                              np.diag([0.0, 0.0, p.I1])), pin.SE3.Identity())
    joint2 = arm.addJoint(joint1, pin.JointModelRZ(),
                          pin.SE3(np.eye(3), np.array([p.l1, 0.0, 0.0])), "joint2")
    arm.appendBodyToJoint(joint2, pin.Inertia(p.m2, np.array([p.lc2, 0.0, 0.0]),
                                              np.diag([0.0, 0.0, p.I2])), pin.SE3.Identity())
    arm.gravity = pin.Motion(np.array([0.0, -p.g, 0.0]), np.zeros(3))
    return arm


def _assert_close(ours, reference, what):
    np.testing.assert_allclose(ours, reference, rtol=PINOCCHIO_RTOL, atol=PINOCCHIO_ATOL,
                               err_msg=what)


@pytest.mark.parametrize("name", sorted(PARAMETER_SETS))
def test_against_pinocchio(name, rng):
    params = PARAMETER_SETS[name]
    arm = pinocchio_arm(params)
    data = arm.createData()
    assert (arm.nq, arm.nv) == (2, 2)
    fns = model_functions()
    p = params.vector()
    q = rng.uniform(-np.pi, np.pi, (N_PINOCCHIO_STATES, 2))
    dq = rng.uniform(-4.0, 4.0, (N_PINOCCHIO_STATES, 2))
    tau = rng.uniform(-20.0, 20.0, (N_PINOCCHIO_STATES, 2))
    for k in range(N_PINOCCHIO_STATES):
        M_pin = pin.crba(arm, data, q[k]).copy()
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T  # crba fills the upper triangle only
        H_pin = pin.nonLinearEffects(arm, data, q[k], dq[k]).copy()
        G_pin = pin.computeGeneralizedGravity(arm, data, q[k]).copy()
        C_pin = pin.computeCoriolisMatrix(arm, data, q[k], dq[k]).copy()
        ddq_pin = pin.aba(arm, data, q[k], dq[k], tau[k]).copy()
        _assert_close(fns.M(q[k], p).full(), M_pin, f"M at state {k}")
        _assert_close(fns.H(q[k], dq[k], p).full().ravel(), H_pin, f"H at state {k}")
        _assert_close(fns.G(q[k], p).full().ravel(), G_pin, f"G at state {k}")
        # C is unique here: linear in q̇ with C q̇ = H − G and Ṁ − 2C skew (Pinocchio's is).
        _assert_close(fns.C(q[k], dq[k], p).full(), C_pin, f"C at state {k}")
        _assert_close(fns.forward(q[k], dq[k], tau[k], np.zeros(2), p).full().ravel(),
                      ddq_pin, f"forward dynamics at state {k}")


@pytest.mark.parametrize("name", sorted(PARAMETER_SETS))
def test_energies_against_pinocchio(model, name, rng):
    sym, dyn, _ = model
    params = PARAMETER_SETS[name]
    arm = pinocchio_arm(params)
    data = arm.createData()
    args = (sym.q, sym.dq, sym.params)
    kinetic = sp.lambdify(args, dyn.kinetic, "numpy")
    potential = sp.lambdify(args, dyn.potential, "numpy")
    p = params.vector()
    for _ in range(100):
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-4.0, 4.0, 2)
        _assert_close(kinetic(q, dq, p), pin.computeKineticEnergy(arm, data, q, dq), "T")
        _assert_close(potential(q, dq, p), pin.computePotentialEnergy(arm, data, q), "U")


def test_pinocchio_sees_a_wrong_parameter(rng):
    """The cross-check can fail: the same comparison with lc2 off by 1 % does not agree."""
    params = PARAMETER_SETS["uniform_rods"]
    arm = pinocchio_arm(dataclasses.replace(params, lc2=params.lc2 * 1.01))
    data = arm.createData()
    q = rng.uniform(-np.pi, np.pi, 2)
    M_pin = pin.crba(arm, data, q).copy()
    M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
    with pytest.raises(AssertionError):
        _assert_close(model_functions().M(q, params.vector()).full(), M_pin, "M")


def test_against_pinocchio_random_arms(rng):
    """A different random arm (l_ci ∈ [0, l_i], I_i ≥ 0) at each of 1000 random states."""
    fns = model_functions()
    for p in _random_params(rng, N_PINOCCHIO_STATES):
        params = RobotParams.from_vector(p)
        arm = pinocchio_arm(params)
        data = arm.createData()
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-4.0, 4.0, 2)
        M_pin = pin.crba(arm, data, q).copy()
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        _assert_close(fns.M(q, p).full(), M_pin, f"M of {params}")
        _assert_close(fns.H(q, dq, p).full().ravel(), pin.nonLinearEffects(arm, data, q, dq),
                      f"H of {params}")
        _assert_close(fns.G(q, p).full().ravel(), pin.computeGeneralizedGravity(arm, data, q),
                      f"G of {params}")
