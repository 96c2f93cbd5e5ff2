"""The four controllers as named CasADi functions, and the closed loop they make.

- ``ct``: computed torque on the nominal model, eq. (4): τ = M₀ζ + H₀.
- ``nn``: CT + FLNN without the robustifying term: τ = M₀ζ + H₀ − Ŵᵀφ, weight law (12).
- ``thm1``: Theorem 1: τ of (8) with u_c of (10), weight law (12).
- ``thm2``: Theorem 2: τ of (8) with u_c of (25), weight law (26), Δ̂ law (27).

Every design constant (k_p, k_v, P, c₀, m, F, κ, ν, the nominal arm, κ₁, κ₂, Γ) enters
through one packed vector ``k`` (:class:`ConstantsLayout`), so the same functions serve the
default design, a changed design and the generated C. The true arm enters through ``p``
and the disturbance amplitudes through ``d`` (τ_d = d ∘ τ_d(t)).

The augmented state is s = (q, q̇, vec Ŵ, Δ̂), vec column-major; ``ct`` has only (q, q̇),
``nn`` and ``thm1`` have no Δ̂.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..caches import cached, freeze_arrays
from ..certify.inertia import inertia_bounds
from ..model.base import RobotModel
from ..model.paper import paper_model
from ..model.sources import robot_model
from ..scenario import PARAM_NAMES, FLNNConfig, Scenario, Trajectory
from ..trajectory import trajectory_function
from .flnn import activation, flnn_input, norm
from .inertia_estimate import estimated_inertia_constants
from .lyapunov_design import lyapunov_design

__all__ = [
    "CONTROLLERS",
    "DELTA_SIZE",
    "ConstantsLayout",
    "ControllerDesign",
    "ControllerFunctions",
    "controller_design",
    "controller_functions",
    "state_size",
    "initial_state",
    "unpack_state",
]

CONTROLLERS = ("ct", "nn", "thm1", "thm2")
"""Controller names, in the order of the comparison."""

DELTA_SIZE = 5
"""Length of Δ = [δ₁, δ₂, δ₃, ‖W‖, c₀] of Theorem 2."""


@dataclass(frozen=True)
class ConstantsLayout:
    """Where each design constant sits in the packed vector ``k``.

    Parameters
    ----------
    neurons : int
        N; sets the size of F.
    joints : int
        n; sets the size of P (2n × 2n).
    params : int
        Length of the arm's parameter vector; sets the size of p0.

    Notes
    -----
    Order: kp, kv, P (2n×2n), c0, m, F (N×N), kappa, nu, p0 (the nominal arm), kappa1,
    kappa2, Gamma (5×5); matrices column-major. The defaults are the paper's arm (n = 2,
    nine parameters).
    """

    neurons: int
    joints: int = 2
    params: int = len(PARAM_NAMES)

    def shapes(self) -> dict[str, tuple[int, int]]:
        """Return the name → shape table in packing order.

        Returns
        -------
        dict of str to (int, int)
            Shapes.

        Notes
        -----
        Scalars are (1, 1).
        """
        n, x = self.neurons, 2 * self.joints
        return {"kp": (1, 1), "kv": (1, 1), "P": (x, x), "c0": (1, 1), "m": (1, 1),
                "F": (n, n), "kappa": (1, 1), "nu": (1, 1), "p0": (self.params, 1),
                "kappa1": (1, 1), "kappa2": (1, 1), "Gamma": (DELTA_SIZE, DELTA_SIZE)}

    @property
    def size(self) -> int:
        """int : length of ``k``."""
        return sum(r * c for r, c in self.shapes().values())

    def pack(self, values: dict[str, np.ndarray | float]) -> np.ndarray:
        """Pack named constants into ``k``.

        Parameters
        ----------
        values : dict
            Every name of :meth:`shapes`.

        Returns
        -------
        (size,) ndarray
            The packed vector.

        Notes
        -----
        Column-major, like CasADi.
        """
        parts = []
        for name, shape in self.shapes().items():
            arr = np.asarray(values[name], dtype=float).reshape(shape)
            parts.append(arr.ravel(order="F"))
        return np.concatenate(parts)

    def unpack(self, k: ca.SX | np.ndarray) -> dict:
        """Split ``k`` (symbolic or numeric) into named, reshaped pieces.

        Parameters
        ----------
        k : casadi.SX or ndarray
            The packed vector.

        Returns
        -------
        dict
            Name → piece (scalars as 1×1 for SX, floats for ndarray).

        Notes
        -----
        Inverse of :meth:`pack`.
        """
        out, start = {}, 0
        for name, (r, c) in self.shapes().items():
            if isinstance(k, np.ndarray):
                piece = k[start:start + r * c].reshape((r, c), order="F")
                out[name] = float(piece[0, 0]) if (r, c) == (1, 1) else \
                    (piece[:, 0] if c == 1 else piece)
            else:
                out[name] = ca.reshape(k[start:start + r * c], r, c)
            start += r * c
        return out


@dataclass(frozen=True)
class ControllerDesign:
    """Numeric design constants shared by the four controllers.

    Parameters
    ----------
    kp, kv : float
        Gains of (4).
    P : (4, 4) ndarray
        Lyapunov matrix used by u_c and the weight laws.
    c0, m : float
        Constants of (10)–(11).
    F : (N, N) ndarray
        Adaptation gain of (12)/(26).
    kappa, nu : float
        κ of (12), ν of (10)/(25).
    p0 : (9,) ndarray
        The nominal arm of (4).
    kappa1, kappa2 : float
        κ₁ of (26), κ₂ of (27).
    Gamma : (5, 5) ndarray
        Γ of (27).
    flnn : FLNNConfig
        The network.

    Notes
    -----
    Built by :func:`controller_design`; :meth:`constants` packs it into the ``k`` input of
    every controller function (layout :class:`ConstantsLayout`). Its arrays are read-only
    copies (:func:`flnn_sym.caches.freeze_arrays`).
    """

    kp: float
    kv: float
    P: np.ndarray
    c0: float
    m: float
    F: np.ndarray
    kappa: float
    nu: float
    p0: np.ndarray
    kappa1: float
    kappa2: float
    Gamma: np.ndarray
    flnn: FLNNConfig

    def __post_init__(self) -> None:
        freeze_arrays(self)

    @property
    def layout(self) -> ConstantsLayout:
        """ConstantsLayout : the packing of :meth:`constants`."""
        return ConstantsLayout(self.flnn.neurons, joints=self.P.shape[0] // 2,
                               params=self.p0.size)

    def constants(self) -> np.ndarray:
        """Return the packed constants vector ``k``.

        Returns
        -------
        ndarray
            See :class:`ConstantsLayout`.

        Notes
        -----
        The input ``k`` of every controller function.
        """
        return self.layout.pack({name: getattr(self, name) for name in self.layout.shapes()})


def controller_design(
    scenario: Scenario, *, P: np.ndarray | None = None, c0: float | None = None,
    m: float | None = None,
) -> ControllerDesign:
    """The design of ``scenario``: P from its Q, c₀ and m from the certified bounds.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    P : (4, 4) ndarray or None
        Override P (a changed design, or a deliberately broken one in the tests).
    c0, m : float or None
        Override c₀ or m.

    Returns
    -------
    ControllerDesign
        The constants.

    Notes
    -----
    By default P solves AᵀP + PA = −Q (:func:`flnn_sym.design.lyapunov_design.lyapunov_design`) and
    c₀, m are :func:`flnn_sym.certify.inertia.inertia_bounds` over the uncertainty box (the
    paper's arm), else the sampled estimate of
    :func:`flnn_sym.design.inertia_estimate.estimated_inertia_constants`.
    """
    if c0 is None or m is None:
        if scenario.is_paper_arm:
            bounds = inertia_bounds(scenario.uncertainty)
            proved_c0, proved_m = bounds.c0, bounds.m
        else:   # no proved bounds for this arm yet: the sampled estimate
            proved_c0, proved_m = estimated_inertia_constants(robot_model(scenario),
                                                              *scenario.box())
        c0 = proved_c0 if c0 is None else c0
        m = proved_m if m is None else m
    return ControllerDesign(
        kp=scenario.gains.kp, kv=scenario.gains.kv,
        P=lyapunov_design(scenario).P if P is None else np.asarray(P, dtype=float),
        c0=float(c0), m=float(m),
        F=scenario.matrix("theorem1.F"), kappa=scenario.theorem1.kappa,
        nu=scenario.theorem1.nu, p0=scenario.nominal_params(),
        kappa1=scenario.theorem2.kappa1, kappa2=scenario.theorem2.kappa2,
        Gamma=scenario.matrix("theorem2.Gamma"), flnn=scenario.flnn,
    )


def state_size(controller: str, neurons: int, joints: int = 2) -> int:
    """Length of the augmented state s of ``controller``.

    Parameters
    ----------
    controller : str
        One of :data:`CONTROLLERS`.
    neurons : int
        N.
    joints : int
        n.

    Returns
    -------
    int
        2n (ct), 2n + nN (nn, thm1), 2n + nN + 5 (thm2); 4, 4 + 2N, 4 + 2N + 5 for two
        joints.

    Notes
    -----
    s = (q, q̇, vec Ŵ, Δ̂).
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {CONTROLLERS}, got {controller!r}")
    x = 2 * joints
    return {"ct": x, "nn": x + joints * neurons, "thm1": x + joints * neurons,
            "thm2": x + joints * neurons + DELTA_SIZE}[controller]


def initial_state(scenario: Scenario, controller: str, *, e0: np.ndarray | None = None,
                  de0: np.ndarray | None = None) -> np.ndarray:
    """s(0): q(0) = q_d(0) + e(0), q̇(0) = q̇_d(0) + ė(0), Ŵ(0) = 0, Δ̂(0) from the scenario.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    controller : str
        One of :data:`CONTROLLERS`.
    e0, de0 : (2,) ndarray or None
        Override the scenario's initial error (the Monte Carlo draws them).

    Returns
    -------
    ndarray
        The initial augmented state.

    Notes
    -----
    For the default scenario q(0) = [1.3, −0.2], q̇(0) = [0.1, −0.8] (docs/paper.md).
    """
    traj = trajectory_function(scenario.trajectory)
    q_d, dq_d, _, _ = (np.array(v).ravel() for v in traj(0.0))
    e = np.array(scenario.initial.e if e0 is None else e0, dtype=float)
    de = np.array(scenario.initial.de if de0 is None else de0, dtype=float)
    n = q_d.size
    s = np.zeros(state_size(controller, scenario.flnn.neurons, n))
    s[:n], s[n:2 * n] = q_d + e, dq_d + de
    if controller == "thm2":
        s[-DELTA_SIZE:] = scenario.theorem2.Delta0
    return s


def unpack_state(s: np.ndarray, controller: str, neurons: int,
                 joints: int = 2) -> dict[str, np.ndarray]:
    """Split augmented state(s) into q, q̇, Ŵ and Δ̂.

    Parameters
    ----------
    s : (size,) or (size, T) ndarray
        One state or a trajectory of states (columns).
    controller : str
        One of :data:`CONTROLLERS`.
    neurons : int
        N.
    joints : int
        n.

    Returns
    -------
    dict
        ``q`` (n, ...), ``dq`` (n, ...), ``W_hat`` (N, n, ...) when present, ``Delta_hat``
        (5, ...) when present.

    Notes
    -----
    vec Ŵ is column-major.
    """
    s = np.asarray(s, dtype=float)
    j = joints
    out = {"q": s[0:j], "dq": s[j:2 * j]}
    if controller != "ct":
        w = s[2 * j:2 * j + j * neurons]
        out["W_hat"] = w.reshape((j, neurons) + w.shape[1:]).swapaxes(0, 1)
    if controller == "thm2":
        out["Delta_hat"] = s[2 * j + j * neurons:]
    return out


@dataclass(frozen=True)
class ControllerFunctions:
    """The named CasADi functions of one controller.

    Parameters
    ----------
    controller : str
        One of :data:`CONTROLLERS`.
    torque : casadi.Function
        ``(q, dq, q_d, dq_d, ddq_d, W_hat, Delta_hat, k) -> (tau, u_c, f_hat)``.
    adaptation : casadi.Function
        ``(q, dq, q_d, dq_d, ddq_d, W_hat, Delta_hat, k) -> (dW_hat, dDelta_hat)``.
    rhs : casadi.Function
        ``(t, s, p, d, k) -> ds``: true plant, controller and adaptation.
    outputs : casadi.Function
        ``(t, s, p, d, k) -> (e, de, tau, u_c, f_hat, f, phi, tau_d)``: what a trajectory
        file records; f is the model error of (5) of the true arm.
    neurons : int
        N.

    Notes
    -----
    Built by :func:`controller_functions` from one symbolic law (:func:`_law`), so the
    torque, the adaptation, the closed loop and the generated C share one expression.
    """

    controller: str
    torque: ca.Function
    adaptation: ca.Function
    rhs: ca.Function
    outputs: ca.Function
    neurons: int

    @property
    def state_size(self) -> int:
        """int : length of s."""
        return state_size(self.controller, self.neurons, self.joints)

    @property
    def joints(self) -> int:
        """int : n, the arm's joint count."""
        return int(self.torque.size1_in(0))


def _law(controller: str, flnn: FLNNConfig, robot: RobotModel, q, dq, q_d, dq_d, ddq_d, W_hat,
         Delta_hat, K):
    """Symbolic torque and adaptation of ``controller``; K = unpacked constants."""
    fns = robot.functions
    j = robot.n
    e, de = q - q_d, dq - dq_d
    x = ca.vertcat(e, de)
    zeta = ddq_d - K["kv"] * de - K["kp"] * e
    tau0 = fns.M(q, K["p0"]) @ zeta + fns.H(q, dq, K["p0"])
    zero_n = ca.SX.zeros(j, 1)
    p_in = flnn_input(e, de, zeta, q)
    phi = activation(p_in, flnn)
    if controller == "ct":
        return tau0, zero_n, zero_n, ca.SX.zeros(*W_hat.shape), ca.SX.zeros(DELTA_SIZE, 1), phi
    B = ca.DM(np.vstack([np.zeros((j, j)), np.eye(j)]))
    BtPx = B.T @ K["P"] @ x                       # Bᵀ P x = (xᵀ P B)ᵀ
    f_hat = W_hat.T @ phi
    kappa = K["kappa1"] if controller == "thm2" else K["kappa"]
    dW_hat = K["F"] @ phi @ BtPx.T - kappa * K["F"] @ W_hat          # (12) / (26)
    dDelta = ca.SX.zeros(DELTA_SIZE, 1)
    if controller == "nn":
        u_c = zero_n
    elif controller == "thm1":
        f_norm = norm(f_hat)
        u_c = -(1 / K["m"]) * K["c0"] * ca.sumsqr(f_hat) / (norm(BtPx) * f_norm + K["nu"]) \
            * BtPx                                                     # (10)
    else:
        x_norm = norm(x)
        Psi = ca.vertcat(1, x_norm, x_norm**2, norm(phi), norm(f_hat))
        s = ca.dot(Delta_hat, Psi)
        u_c = -(1 / K["m"]) * s**2 / (norm(BtPx) * s + K["nu"]) * BtPx   # (25)
        dDelta = K["Gamma"] @ (norm(BtPx) * Psi) - K["kappa2"] * K["Gamma"] @ Delta_hat  # (27)
    tau = tau0 - f_hat + u_c                                               # (8)
    return tau, u_c, f_hat, dW_hat, dDelta, phi


@cached(maxsize=64)
def controller_functions(controller: str, flnn: FLNNConfig, trajectory: Trajectory,
                         robot: RobotModel | None = None) -> ControllerFunctions:
    """Build the CasADi functions of ``controller`` (cached).

    Parameters
    ----------
    controller : str
        One of :data:`CONTROLLERS`.
    flnn : FLNNConfig
        The network (fixes N and φ).
    trajectory : Trajectory
        q_d(t), τ_d(t) (used by ``rhs`` and ``outputs``).
    robot : RobotModel or None
        The arm (n joints, its parameter vector p); None is the paper's two-link arm.

    Returns
    -------
    ControllerFunctions
        Named functions ``flnn_<controller>_torque``, ``..._adaptation``, ``..._rhs``,
        ``..._outputs``.

    Notes
    -----
    The closed loop integrates q̈ = M(q; p)⁻¹(τ − H(q, q̇; p) − d ∘ τ_d(t)) of the true arm p,
    eq. (1), with τ from the controller and Ŵ̇, Δ̂̇ from its laws.
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {CONTROLLERS}, got {controller!r}")
    robot = paper_model() if robot is None else robot
    n, j = flnn.neurons, robot.n
    layout = ConstantsLayout(n, joints=j, params=len(robot.param_names))
    q, dq = ca.SX.sym("q", j), ca.SX.sym("dq", j)
    q_d, dq_d, ddq_d = ca.SX.sym("q_d", j), ca.SX.sym("dq_d", j), ca.SX.sym("ddq_d", j)
    W_hat = ca.SX.sym("W_hat", n, j)
    Delta_hat = ca.SX.sym("Delta_hat", DELTA_SIZE)
    k = ca.SX.sym("k", layout.size)
    K = layout.unpack(k)
    tau, u_c, f_hat, dW, dDelta, _ = _law(controller, flnn, robot, q, dq, q_d, dq_d, ddq_d, W_hat,
                                          Delta_hat, K)
    law_in = [q, dq, q_d, dq_d, ddq_d, W_hat, Delta_hat, k]
    law_names = ["q", "dq", "q_d", "dq_d", "ddq_d", "W_hat", "Delta_hat", "k"]
    torque = ca.Function(f"flnn_{controller}_torque", law_in, [tau, u_c, f_hat], law_names,
                         ["tau", "u_c", "f_hat"])
    adaptation = ca.Function(f"flnn_{controller}_adaptation", law_in, [dW, dDelta], law_names,
                             ["dW_hat", "dDelta_hat"])

    # closed loop
    t = ca.SX.sym("t")
    s = ca.SX.sym("s", state_size(controller, n, j))
    p = ca.SX.sym("p", len(robot.param_names))
    d = ca.SX.sym("d", j)
    qs, dqs = s[0:j], s[j:2 * j]
    Ws = ca.reshape(s[2 * j:2 * j + j * n], n, j) if controller != "ct" else ca.SX.zeros(n, j)
    Ds = s[2 * j + j * n:] if controller == "thm2" else ca.SX.zeros(DELTA_SIZE, 1)
    traj = trajectory_function(trajectory)
    qd_t, dqd_t, ddqd_t, taud_t = traj(t)
    tau_d = d * taud_t
    tau_s, u_c_s, f_hat_s, dW_s, dD_s, phi_s = _law(controller, flnn, robot, qs, dqs, qd_t,
                                                     dqd_t, ddqd_t, Ws, Ds, K)
    fns = robot.functions
    ddq = fns.forward(qs, dqs, tau_s, tau_d, p)
    parts = [dqs, ddq]
    if controller != "ct":
        parts.append(ca.reshape(dW_s, j * n, 1))
    if controller == "thm2":
        parts.append(dD_s)
    rhs = ca.Function(f"flnn_{controller}_rhs", [t, s, p, d, k], [ca.vertcat(*parts)],
                      ["t", "s", "p", "d", "k"], ["ds"])
    e, de = qs - qd_t, dqs - dqd_t
    zeta = ddqd_t - K["kv"] * de - K["kp"] * e
    M_true, M_nom = fns.M(qs, p), fns.M(qs, K["p0"])
    delta_M = M_nom - M_true
    delta_H = fns.H(qs, dqs, K["p0"]) - fns.H(qs, dqs, p)
    f = fns.M_inv(qs, p) @ (delta_M @ zeta + delta_H - tau_d)                  # (5)
    outputs = ca.Function(
        f"flnn_{controller}_outputs", [t, s, p, d, k],
        [e, de, tau_s, u_c_s, f_hat_s, f, phi_s, tau_d],
        ["t", "s", "p", "d", "k"], ["e", "de", "tau", "u_c", "f_hat", "f", "phi", "tau_d"])
    return ControllerFunctions(controller=controller, torque=torque, adaptation=adaptation,
                               rhs=rhs, outputs=outputs, neurons=n)


