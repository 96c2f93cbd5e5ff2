"""The robot model: the one interface through which every stage reads an arm.

A serial arm of n joints enters flnn_sym as a :class:`RobotModel`: its joints, the names and
default values of the parameter vector p its dynamics depend on, and named CasADi functions
of eq. (1), M(q, p) q̈ + C(q, q̇, p) q̇ + G(q, p) + τ_d = τ (:class:`ModelFunctions`). Each
robot source (the paper's two-link arm, a planar n-link arm from link parameters, a URDF
file) is a module of this package that returns one; nothing outside the package assumes a
joint count.

The parameter vector p is the model's own: the nine physical constants of the paper's arm,
(m, l, l_c, I) per link of a planar arm, or per-link scale factors of a URDF's masses and
inertias. A scenario's nominal model, true arm and uncertainty box are values of p.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

__all__ = ["JOINT_TYPES", "ModelError", "ModelFunctions", "RobotModel", "model_functions_from"]

JOINT_TYPES = ("revolute", "prismatic")
"""The joint types a serial arm may have."""


class ModelError(ValueError):
    """A robot description that does not define a serial arm flnn_sym can use.

    Notes
    -----
    Its message is one line that names the offending field (a file, a joint, a link, a
    parameter) and the rule it breaks; the command line prints it and exits 2.
    """


@dataclass(frozen=True)
class ModelFunctions:
    """Named CasADi functions of an n-joint arm; ``p`` is the model's parameter vector.

    Parameters
    ----------
    M : casadi.Function
        ``M(q, p) -> M`` (n, n), the inertia matrix.
    C : casadi.Function
        ``C(q, dq, p) -> C`` (n, n), the Coriolis/centripetal matrix with Ṁ − 2C skew.
    G : casadi.Function
        ``G(q, p) -> G`` (n, 1), the gravity torques.
    H : casadi.Function
        ``H(q, dq, p) -> H`` (n, 1), C q̇ + G.
    M_inv : casadi.Function
        ``M_inv(q, p) -> M_inv`` (n, n), a straight-line expression (no linear-solver call),
        so that generated C contains none.
    forward : casadi.Function
        ``forward(q, dq, tau, tau_d, p) -> ddq``: q̈ = M⁻¹(τ − H − τ_d).

    Notes
    -----
    Every function is built from SX, so that it can be embedded in larger SX graphs (the
    closed loop, the generated C) and differentiated.
    """

    M: ca.Function
    C: ca.Function
    G: ca.Function
    H: ca.Function
    M_inv: ca.Function
    forward: ca.Function

    @property
    def n(self) -> int:
        """int : The number of joints."""
        return int(self.M.size1_out(0))


@dataclass(frozen=True)
class RobotModel:
    """A serial arm as every stage of flnn_sym sees it.

    Parameters
    ----------
    name : str
        Short name, e.g. ``paper``, ``planar3`` or the URDF's robot name.
    source : str
        One line saying where the model came from and how it was built, for the derivation
        document (e.g. the URDF file, its SHA-256 and the library that built the functions).
    joints : tuple of str
        Joint names, root to tip; n = ``len(joints)``.
    joint_types : tuple of str
        One of :data:`JOINT_TYPES` per joint.
    param_names : tuple of str
        Names of the entries of p, in order.
    default_params : tuple of float
        The arm as described (the URDF's own values, the given link parameters).
    configuration : tuple of int
        Indices of the joint coordinates M depends on (for a planar arm, q₂ … q_n): the
        inertia bounds range over these and over the parameter box.
    functions : ModelFunctions
        M, C, G, H, M⁻¹ and the forward dynamics.
    check_params : callable or None
        The source's physical rules on a parameter vector (positive masses, a centre of mass
        on its link, ...): ``check_params(p)`` raises :class:`ModelError` naming the entry and
        the rule. :meth:`params` calls it after its own checks.

    Notes
    -----
    Frozen, compared and hashed by value except for ``functions`` and ``check_params``
    (which follow from the rest), so a model keys caches; build one through a robot source's
    constructor, which validates the description and raises :class:`ModelError`.
    """

    name: str
    source: str
    joints: tuple[str, ...]
    joint_types: tuple[str, ...]
    param_names: tuple[str, ...]
    default_params: tuple[float, ...]
    configuration: tuple[int, ...]
    functions: ModelFunctions = field(compare=False)
    check_params: Callable[[np.ndarray], None] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        n = len(self.joints)
        if n < 1:
            raise ModelError(f"robot {self.name}: joints must name at least one joint")
        if len(self.joint_types) != n:
            raise ModelError(f"robot {self.name}: joint_types must have one entry per joint")
        bad = [t for t in self.joint_types if t not in JOINT_TYPES]
        if bad:
            raise ModelError(f"robot {self.name}: joint type {bad[0]!r} must be one of "
                             f"{', '.join(JOINT_TYPES)}")
        if len(self.default_params) != len(self.param_names):
            raise ModelError(f"robot {self.name}: default_params must have one entry per "
                             "parameter name")
        if any(not 0 <= i < n for i in self.configuration):
            raise ModelError(f"robot {self.name}: configuration must index joints 0..{n - 1}")
        if self.functions.n != n:
            raise ModelError(f"robot {self.name}: M is {self.functions.n} x "
                             f"{self.functions.n} for {n} joints")

    @property
    def n(self) -> int:
        """int : The number of joints."""
        return len(self.joints)

    def params(self, values) -> np.ndarray:
        """Validate a parameter vector of this arm.

        Parameters
        ----------
        values : sequence of float
            One value per entry of :attr:`param_names`.

        Returns
        -------
        numpy.ndarray
            The values as a float vector.

        Raises
        ------
        ModelError
            When the length is wrong or a value is not finite.

        Notes
        -----
        The length and finiteness are checked here, then the source's own physical rules
        (:attr:`check_params`).
        """
        p = np.asarray(values, dtype=float).reshape(-1)
        if p.size != len(self.param_names):
            raise ModelError(f"robot {self.name}: p must have {len(self.param_names)} entries "
                             f"({', '.join(self.param_names)}), got {p.size}")
        for name, v in zip(self.param_names, p, strict=True):
            if not math.isfinite(v):
                raise ModelError(f"robot {self.name}: parameter {name} must be finite, got {v}")
        if self.check_params is not None:
            self.check_params(p)
        return p


def model_functions_from(q: ca.SX, dq: ca.SX, p: ca.SX, M: ca.SX, C: ca.SX, G: ca.SX, *,
                         prefix: str) -> ModelFunctions:
    """Named functions of eq. (1) from SX expressions of M, C and G.

    Parameters
    ----------
    q, dq : casadi.SX
        (n, 1) joint coordinates and velocities.
    p : casadi.SX
        The parameter vector.
    M, C, G : casadi.SX
        (n, n), (n, n) and (n, 1) in q, q̇ and p.
    prefix : str
        Prefix of the functions' names, e.g. ``flnn_planar3``.

    Returns
    -------
    ModelFunctions
        M⁻¹ and q̈ come from an unpivoted LDLᵀ factorisation written out in SX (M is
        symmetric positive definite), so no function calls a linear solver.

    Notes
    -----
    For n = 1 and 2 the factorisation is as short as the adjugate formula.
    """
    n = int(q.numel())
    tau, tau_d = ca.SX.sym("tau", n), ca.SX.sym("tau_d", n)
    H = C @ dq + G
    M_inv = _spd_inverse(M)
    ddq = M_inv @ (tau - H - tau_d)
    return ModelFunctions(
        M=ca.Function(f"{prefix}_M", [q, p], [M], ["q", "p"], ["M"]),
        C=ca.Function(f"{prefix}_C", [q, dq, p], [C], ["q", "dq", "p"], ["C"]),
        G=ca.Function(f"{prefix}_G", [q, p], [G], ["q", "p"], ["G"]),
        H=ca.Function(f"{prefix}_H", [q, dq, p], [H], ["q", "dq", "p"], ["H"]),
        M_inv=ca.Function(f"{prefix}_M_inv", [q, p], [M_inv], ["q", "p"], ["M_inv"]),
        forward=ca.Function(f"{prefix}_forward", [q, dq, tau, tau_d, p], [ddq],
                            ["q", "dq", "tau", "tau_d", "p"], ["ddq"]),
    )


def _spd_inverse(M: ca.SX) -> ca.SX:
    """The inverse of a symmetric positive definite SX matrix by LDLᵀ, written out."""
    n = M.size1()
    L = [[ca.SX(0) for _ in range(n)] for _ in range(n)]
    D = [ca.SX(0) for _ in range(n)]
    for j in range(n):
        D[j] = M[j, j] - sum((L[j][k] * L[j][k] * D[k] for k in range(j)), ca.SX(0))
        L[j][j] = ca.SX(1)
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum((L[i][k] * L[j][k] * D[k] for k in range(j)),
                                     ca.SX(0))) / D[j]
    # inverse of the unit lower-triangular L by forward substitution
    Linv = [[ca.SX(0) for _ in range(n)] for _ in range(n)]
    for i in range(n):
        Linv[i][i] = ca.SX(1)
        for j in range(i):
            Linv[i][j] = -sum((L[i][k] * Linv[k][j] for k in range(j, i)), ca.SX(0))
    out = ca.SX(n, n)
    for i in range(n):
        for j in range(i, n):
            v = sum((Linv[k][i] * Linv[k][j] / D[k] for k in range(j, n)), ca.SX(0))
            out[i, j] = v
            out[j, i] = v
    return out
