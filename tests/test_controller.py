"""Tests of flnn_sym/design/controller.py and flnn_sym/design/flnn.py: the four laws against
NumPy."""

import casadi as ca
import numpy as np
import pytest
from tolerances import NUMERIC_ATOL, NUMERIC_RTOL

from benchmarks.bench import numpy_thm1_rhs
from flnn_sym.design.controller import (
    CONTROLLERS,
    DELTA_SIZE,
    ConstantsLayout,
    controller_design,
    controller_functions,
    initial_state,
    state_size,
    unpack_state,
)
from flnn_sym.design.flnn import flnn_function, norm
from flnn_sym.scenario import FLNNConfig


def _alpha_model(a, g, q, dq):
    """Section 4's printed model in α (independent of the SymPy derivation)."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    M = np.array([[a[0] + 2 * a[3] * c2, a[2] + a[3] * c2], [a[2] + a[3] * c2, a[1]]])
    H = np.array([-a[3] * s2 * (2 * dq[0] * dq[1] + dq[1] ** 2)
                  + a[4] * g * np.cos(q[0]) + a[5] * g * np.cos(q[0] + q[1]),
                  a[3] * s2 * dq[0] ** 2 + a[5] * g * np.cos(q[0] + q[1])])
    return M, H


def _numpy_law(name, scenario, design, q, dq, q_d, dq_d, ddq_d, W_hat, Delta_hat):
    """The laws (4), (8), (10), (12), (25)–(27) typed in NumPy from SPEC.md."""
    e, de = q - q_d, dq - dq_d
    x = np.concatenate([e, de])
    zeta = ddq_d - design.kv * de - design.kp * e
    M0, H0 = _alpha_model(scenario.robot_nominal.alpha(), scenario.robot_nominal.g, q, dq)
    tau0 = M0 @ zeta + H0
    if name == "ct":
        return tau0, np.zeros_like(W_hat), np.zeros(DELTA_SIZE)
    phi = 1 / (1 + np.exp(-np.concatenate([[1.0], e, de, zeta, np.abs(q)])))
    f_hat = W_hat.T @ phi
    BtPx = design.P[:, 2:].T @ x
    kappa = design.kappa1 if name == "thm2" else design.kappa
    dW = design.F @ np.outer(phi, BtPx) - kappa * design.F @ W_hat
    dD = np.zeros(DELTA_SIZE)
    u_c = np.zeros(2)
    if name == "thm1":
        u_c = -(1 / design.m) * design.c0 * (f_hat @ f_hat) / (
            np.linalg.norm(BtPx) * np.linalg.norm(f_hat) + design.nu) * BtPx
    elif name == "thm2":
        xn = np.linalg.norm(x)
        Psi = np.array([1.0, xn, xn**2, np.linalg.norm(phi), np.linalg.norm(f_hat)])
        s = Delta_hat @ Psi
        u_c = -(1 / design.m) * s**2 / (np.linalg.norm(BtPx) * s + design.nu) * BtPx
        dD = design.Gamma @ (np.linalg.norm(BtPx) * Psi) - design.kappa2 * design.Gamma @ Delta_hat
    return tau0 - f_hat + u_c, dW, dD


def _random_inputs(rng, n):
    q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
    q_d, dq_d, ddq_d = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)
    W_hat = rng.normal(0, 1, (n, 2))
    Delta_hat = rng.uniform(0, 2, DELTA_SIZE)
    return q, dq, q_d, dq_d, ddq_d, W_hat, Delta_hat


@pytest.mark.parametrize("name", CONTROLLERS)
def test_torque_and_adaptation_match_numpy(name, paper_scenario, paper_bounds, rng):
    design = controller_design(paper_scenario)
    fns = controller_functions(name, paper_scenario.flnn, paper_scenario.trajectory)
    k = design.constants()
    for _ in range(300):
        args = _random_inputs(rng, paper_scenario.flnn.neurons)
        tau, _, _ = (np.array(v).ravel() for v in fns.torque(*args, k))
        dW, dD = fns.adaptation(*args, k)
        tau_ref, dW_ref, dD_ref = _numpy_law(name, paper_scenario, design, *args)
        np.testing.assert_allclose(tau, tau_ref, rtol=NUMERIC_RTOL, atol=NUMERIC_ATOL)
        np.testing.assert_allclose(np.array(dW), dW_ref, rtol=NUMERIC_RTOL, atol=NUMERIC_ATOL)
        np.testing.assert_allclose(np.array(dD).ravel(), dD_ref, rtol=NUMERIC_RTOL,
                                   atol=NUMERIC_ATOL)


def test_numpy_reference_catches_a_wrong_law(paper_scenario, paper_bounds, rng):
    """The comparison above can fail: a design with c0 doubled gives a different torque."""
    design = controller_design(paper_scenario)
    wrong = controller_design(paper_scenario, c0=2 * design.c0)
    fns = controller_functions("thm1", paper_scenario.flnn, paper_scenario.trajectory)
    args = _random_inputs(rng, paper_scenario.flnn.neurons)
    tau = np.array(fns.torque(*args, wrong.constants())[0]).ravel()
    tau_ref = _numpy_law("thm1", paper_scenario, design, *args)[0]
    assert not np.allclose(tau, tau_ref, rtol=NUMERIC_RTOL, atol=NUMERIC_ATOL)


def test_closed_loop_rhs_matches_bench_reference(paper_scenario, paper_bounds, rng):
    """The generated thm1 closed loop equals the NumPy closed loop of flnn-sym bench."""
    design = controller_design(paper_scenario)
    fns = controller_functions("thm1", paper_scenario.flnn, paper_scenario.trajectory)
    reference = numpy_thm1_rhs(paper_scenario)
    p, d, k = paper_scenario.robot_true.vector(), np.ones(2), design.constants()
    for _ in range(200):
        t = rng.uniform(0, 20)
        s = np.concatenate([rng.uniform(-2, 2, 4), rng.normal(0, 1, fns.state_size - 4)])
        ds = np.array(fns.rhs(t, s, p, d, k)).ravel()
        np.testing.assert_allclose(ds, reference(t, s), rtol=NUMERIC_RTOL, atol=NUMERIC_ATOL)


def test_constants_layout_round_trip(paper_scenario, paper_bounds):
    design = controller_design(paper_scenario)
    layout = design.layout
    k = design.constants()
    assert k.size == layout.size
    parts = layout.unpack(k)
    np.testing.assert_array_equal(parts["P"], design.P)
    np.testing.assert_array_equal(parts["F"], design.F)
    np.testing.assert_array_equal(parts["Gamma"], design.Gamma)
    np.testing.assert_array_equal(parts["p0"], paper_scenario.robot_nominal.vector())
    assert parts["c0"] == design.c0 and parts["m"] == design.m
    assert ConstantsLayout(3).size == layout.size - 81 + 9


def test_initial_state_matches_spec(paper_scenario):
    s = initial_state(paper_scenario, "thm2")
    np.testing.assert_allclose(s[:4], [1.3, -0.2, 0.1, -0.8], rtol=0, atol=NUMERIC_ATOL)
    assert s.size == state_size("thm2", 9) == 4 + 18 + 5
    assert np.all(s[4:] == 0)


def test_unpack_state_is_column_major(rng):
    W = rng.normal(size=(9, 2))
    s = np.concatenate([[1, 2, 3, 4], W.ravel(order="F"), [5, 6, 7, 8, 9]])
    parts = unpack_state(s, "thm2", 9)
    np.testing.assert_array_equal(parts["W_hat"], W)
    np.testing.assert_array_equal(parts["Delta_hat"], [5, 6, 7, 8, 9])
    with pytest.raises(ValueError, match="controller"):
        state_size("pid", 9)


def test_norm_is_exact_and_differentiable_at_zero(rng):
    v = ca.SX.sym("v", 3)
    f = ca.Function("f", [v], [norm(v), ca.jacobian(norm(v), v)])
    value, jac = f(np.zeros(3))
    assert float(value) == 0.0 and np.all(np.array(jac) == 0.0)
    w = rng.normal(size=3)
    value, jac = f(w)
    np.testing.assert_allclose(float(value), np.linalg.norm(w), rtol=NUMERIC_RTOL)
    np.testing.assert_allclose(np.array(jac).ravel(), w / np.linalg.norm(w), rtol=NUMERIC_RTOL)


def test_rbf_activation(rng):
    centers = rng.normal(size=(4, 9))
    widths = rng.uniform(0.5, 2, 4)
    config = FLNNConfig(neurons=4, activation="rbf", centers=tuple(map(tuple, centers)),
                        widths=tuple(widths))
    p = rng.normal(size=9)
    phi = np.array(flnn_function(config)(p)).ravel()
    expected = np.exp(-np.sum((p - centers) ** 2, axis=1) / (2 * widths**2))
    np.testing.assert_allclose(phi, expected, rtol=NUMERIC_RTOL)


def test_sigmoid_with_input_weights(rng):
    V = rng.normal(size=(5, 9))
    config = FLNNConfig(neurons=5, activation="sigmoid", input_weights=tuple(map(tuple, V)))
    p = rng.normal(size=9)
    phi = np.array(flnn_function(config)(p)).ravel()
    np.testing.assert_allclose(phi, 1 / (1 + np.exp(-V @ p)), rtol=NUMERIC_RTOL)
