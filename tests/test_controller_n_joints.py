"""The controllers for an n-joint arm (flnn_sym.design.controller with a RobotModel): the
closed loop of a planar three-link arm, checked against its own model and against physics."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import scipy.linalg

from flnn_sym.design.controller import ConstantsLayout, controller_functions, unpack_state
from flnn_sym.design.flnn import input_size
from flnn_sym.model.planar import planar3_model
from flnn_sym.scenario import FLNNConfig, Trajectory, state_matrix
from flnn_sym.trajectory import trajectory_function

TRAJECTORY = Trajectory(q_d=("0.5*sin(t)", "0.3*cos(2*t)", "-0.2*sin(t)"),
                        tau_d=("0", "0", "0"))


def _constants(robot, neurons: int, *, kp=10.0, kv=7.0) -> np.ndarray:
    n = robot.n
    A = state_matrix(kp, kv, n)
    P = scipy.linalg.solve_continuous_lyapunov(A.T, -np.eye(2 * n))
    layout = ConstantsLayout(neurons, joints=n, params=len(robot.param_names))
    return layout.pack({"kp": kp, "kv": kv, "P": P, "c0": 0.5, "m": 0.2,
                        "F": 10 * np.eye(neurons), "kappa": 0.01, "nu": 0.1,
                        "p0": np.array(robot.default_params), "kappa1": 0.01, "kappa2": 0.01,
                        "Gamma": np.eye(5)})


@pytest.fixture(scope="module")
def robot():
    return planar3_model()


@pytest.mark.fast
def test_sizes_follow_the_joint_count(robot):
    neurons = input_size(robot.n)
    fns = controller_functions("thm2", FLNNConfig(neurons=neurons, activation="sigmoid"),
                               TRAJECTORY, robot)
    assert neurons == 13 and fns.joints == 3
    assert fns.state_size == 2 * 3 + 3 * neurons + 5
    assert fns.rhs.size1_in(1) == fns.state_size
    assert fns.rhs.size1_in(2) == len(robot.param_names) == 13
    assert fns.torque.size1_out(0) == 3
    s = np.arange(fns.state_size, dtype=float)
    parts = unpack_state(s, "thm2", neurons, joints=3)
    assert parts["q"].tolist() == [0, 1, 2] and parts["dq"].tolist() == [3, 4, 5]
    assert parts["W_hat"].shape == (neurons, 3) and parts["Delta_hat"].size == 5


@pytest.mark.fast
def test_the_loop_integrates_the_arms_own_forward_dynamics(robot):
    """q̈ of the closed loop is the model's M⁻¹(τ − H − τ_d) with τ the controller's."""
    neurons = input_size(robot.n)
    flnn = FLNNConfig(neurons=neurons, activation="sigmoid")
    fns = controller_functions("thm1", flnn, TRAJECTORY, robot)
    rng = np.random.default_rng(3)
    k = _constants(robot, neurons)
    p = np.array(robot.default_params) * rng.uniform(0.9, 1.1, len(robot.param_names))
    for _ in range(5):
        s = rng.normal(size=fns.state_size)
        t = rng.uniform(0, 5)
        ds = np.asarray(fns.rhs(t, s, p, np.zeros(3), k)).ravel()
        e, de, tau = (np.asarray(v).ravel() for v in fns.outputs(t, s, p, np.zeros(3), k)[:3])
        q, dq = s[:3], s[3:6]
        ddq = np.asarray(robot.functions.forward(q, dq, tau, np.zeros(3), p)).ravel()
        assert np.allclose(ds[:3], dq) and np.allclose(ds[3:6], ddq, rtol=1e-12, atol=1e-12)


def test_computed_torque_on_the_exact_model_tracks_exactly(robot):
    """Computed torque with the true arm as nominal and no disturbance: e(0) = 0 stays 0, and
    an initial error decays as ë + k_v ė + k_p e = 0 (the same in every joint)."""
    fns = controller_functions("ct", FLNNConfig(neurons=13, activation="sigmoid"),
                               TRAJECTORY, robot)
    k = _constants(robot, 13)
    p = np.array(robot.default_params)
    t = ca.SX.sym("t")
    s = ca.SX.sym("s", fns.state_size)
    ode = {"x": s, "t": t, "ode": fns.rhs(t, s, p, ca.DM.zeros(3), k)}
    grid = np.linspace(0, 2, 21)
    sim = ca.integrator("ct3", "cvodes", ode, 0, grid, {"abstol": 1e-11, "reltol": 1e-11})
    traj = trajectory_function(TRAJECTORY)
    qd0, dqd0 = (np.asarray(v).ravel() for v in traj(0.0)[:2])
    e0 = np.array([0.1, -0.05, 0.02])
    xs = np.asarray(sim(x0=np.concatenate([qd0 + e0, dqd0]))["xf"])
    kp, kv = 10.0, 7.0
    for i, ti in enumerate(grid):
        qd = np.asarray(traj(ti)[0]).ravel()
        # e(t) of ë + kv ė + kp e = 0, e(0) = e0, ė(0) = 0: roots -2 and -5
        r1, r2 = np.roots([1, kv, kp])
        c2 = -r1 * e0 / (r2 - r1)
        c1 = e0 - c2
        expected = c1 * np.exp(r1 * ti) + c2 * np.exp(r2 * ti)
        assert np.allclose(xs[:3, i] - qd, expected, atol=1e-7), ti
