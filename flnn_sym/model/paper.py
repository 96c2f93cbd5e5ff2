"""The planar two-link arm, derived from its Lagrangian, proved against the paper, made numeric.

Stage 1 of the pipeline. :func:`build_dynamics` derives M(q), C(q, q̇) (Christoffel symbols)
and G(q) of eq. (1) from the kinetic and potential energy of two rigid links with general
m_i, l_i, l_ci, I_i and g. :func:`printed_model` is Section 4's model in α₁…α₆, as printed
(with the gravity erratum of docs/paper.md fixed). :func:`check_dynamics` proves, by simplifying
to exactly zero, that the two agree under the α map of docs/paper.md, that M = Mᵀ, that Ṁ − 2C is
skew-symmetric, that H = C q̇ + G, that M q̈ + H is the Euler–Lagrange torque, and that
M q̈ + H = Y(q, q̇, q̈) α with the regressor Y derived by differentiation.

:func:`model_functions` crosses to numbers once: named ``casadi.Function`` objects for M, C,
G, H, M⁻¹ and the forward dynamics, with the parameter vector ``p`` (order
:data:`flnn_sym.scenario.PARAM_NAMES`) as an input.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import sympy as sp

from ..caches import cached
from ..derivation.checks import Check, check_identity
from ..expressions import matrix_to_casadi
from ..scenario import PARAM_NAMES
from .base import ModelFunctions, RobotModel

__all__ = [
    "RobotSymbols",
    "Dynamics",
    "robot_symbols",
    "build_dynamics",
    "printed_model",
    "alpha_map",
    "regressor",
    "euler_lagrange_torque",
    "check_dynamics",
    "model_functions",
    "paper_model",
]


@dataclass(frozen=True)
class RobotSymbols:
    """SymPy symbols of the arm.

    Parameters
    ----------
    q, dq, ddq : (2, 1) sympy.Matrix
        Joint angles, velocities and accelerations.
    params : tuple of sympy.Symbol
        m1, m2, l1, l2, lc1, lc2, I1, I2, g, in :data:`PARAM_NAMES` order.
    alpha : (6, 1) sympy.Matrix
        α₁…α₆ of Section 4 as free symbols.

    Notes
    -----
    Created by :func:`robot_symbols`; never bind a number to these names.
    """

    q: sp.Matrix
    dq: sp.Matrix
    ddq: sp.Matrix
    params: tuple[sp.Symbol, ...]
    alpha: sp.Matrix

    def param(self, name: str) -> sp.Symbol:
        """Return the symbol of the physical parameter ``name``.

        Parameters
        ----------
        name : str
            One of :data:`PARAM_NAMES`.

        Returns
        -------
        sympy.Symbol
            The symbol.

        Notes
        -----
        Symbols are positive where the parameter is (masses, lengths, g).
        """
        return self.params[PARAM_NAMES.index(name)]


def robot_symbols() -> RobotSymbols:
    """Create the symbols of the two-link arm.

    Returns
    -------
    RobotSymbols
        Real joint symbols, positive masses, lengths and g, non-negative inertias.

    Notes
    -----
    A pure factory: every call returns equal symbols.
    """
    q = sp.Matrix(sp.symbols("q1 q2", real=True))
    dq = sp.Matrix(sp.symbols("dq1 dq2", real=True))
    ddq = sp.Matrix(sp.symbols("ddq1 ddq2", real=True))
    params = tuple(
        sp.Symbol(name, nonnegative=True) if name.startswith("I") or name.startswith("lc")
        else sp.Symbol(name, positive=True)
        for name in PARAM_NAMES
    )
    alpha = sp.Matrix(sp.symbols("alpha1:7", real=True))
    return RobotSymbols(q=q, dq=dq, ddq=ddq, params=params, alpha=alpha)


@dataclass(frozen=True)
class Dynamics:
    """Symbolic model of eq. (1): M(q) q̈ + C(q, q̇) q̇ + G(q) + τ_d = τ.

    Parameters
    ----------
    M : (2, 2) sympy.Matrix
        Inertia matrix.
    C : (2, 2) sympy.Matrix
        Coriolis/centripetal matrix.
    G : (2, 1) sympy.Matrix
        Gravity torques.
    H : (2, 1) sympy.Matrix
        C q̇ + G.
    kinetic : sympy.Expr
        Kinetic energy T(q, q̇).
    potential : sympy.Expr
        Potential energy U(q).

    Notes
    -----
    A frozen container built in one step by :func:`build_dynamics` or
    :func:`printed_model` (STYLE 3).
    """

    M: sp.Matrix
    C: sp.Matrix
    G: sp.Matrix
    H: sp.Matrix
    kinetic: sp.Expr
    potential: sp.Expr


def _christoffel(M: sp.Matrix, q: sp.Matrix, dq: sp.Matrix) -> sp.Matrix:
    n = M.shape[0]
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = sp.Rational(1, 2) * sum(
                (sp.diff(M[k, j], q[i]) + sp.diff(M[k, i], q[j]) - sp.diff(M[i, j], q[k])) * dq[i]
                for i in range(n)
            )
    return C.applyfunc(sp.simplify)


def build_dynamics(sym: RobotSymbols) -> Dynamics:
    """Derive M, C, G of the planar two-link arm from its Lagrangian.

    Parameters
    ----------
    sym : RobotSymbols
        The symbols.

    Returns
    -------
    Dynamics
        M = ∂²T/∂q̇², C from the Christoffel symbols of M, G = ∂U/∂q.

    Notes
    -----
    Link i has mass m_i, length l_i, centre of mass at l_ci from its joint and centroidal
    inertia I_i; q₁ is measured from the horizontal, q₂ relative to link 1, gravity along −y.
    Centre-of-mass positions r₁ = l_c1(cos q₁, sin q₁), r₂ = l₁(cos q₁, sin q₁) +
    l_c2(cos(q₁+q₂), sin(q₁+q₂)); T = Σ ½m_i|ṙ_i|² + ½I₁q̇₁² + ½I₂(q̇₁+q̇₂)²;
    U = g(m₁ y₁ + m₂ y₂).
    """
    q1, q2 = sym.q
    m1, m2, l1, _l2, lc1, lc2, I1, I2, g = sym.params
    t = sp.Symbol("t_aux", real=True)
    qt = [sp.Function("q1_aux")(t), sp.Function("q2_aux")(t)]
    r1 = sp.Matrix([lc1 * sp.cos(qt[0]), lc1 * sp.sin(qt[0])])
    r2 = sp.Matrix([l1 * sp.cos(qt[0]) + lc2 * sp.cos(qt[0] + qt[1]),
                    l1 * sp.sin(qt[0]) + lc2 * sp.sin(qt[0] + qt[1])])
    v1, v2 = r1.diff(t), r2.diff(t)
    omega1, omega2 = qt[0].diff(t), qt[0].diff(t) + qt[1].diff(t)
    kinetic_t = (sp.Rational(1, 2) * m1 * (v1.T * v1)[0] + sp.Rational(1, 2) * m2 * (v2.T * v2)[0]
                 + sp.Rational(1, 2) * I1 * omega1**2 + sp.Rational(1, 2) * I2 * omega2**2)
    potential_t = g * (m1 * r1[1] + m2 * r2[1])
    back = {qt[0].diff(t): sym.dq[0], qt[1].diff(t): sym.dq[1]}
    kinetic = sp.simplify(kinetic_t.subs(back).subs({qt[0]: q1, qt[1]: q2}))
    potential = sp.simplify(potential_t.subs({qt[0]: q1, qt[1]: q2}))
    M = sp.hessian(kinetic, list(sym.dq)).applyfunc(lambda e: sp.simplify(sp.trigsimp(e)))
    C = _christoffel(M, sym.q, sym.dq)
    G = sp.Matrix([sp.diff(potential, qi) for qi in sym.q]).applyfunc(sp.simplify)
    H = (C * sym.dq + G).applyfunc(sp.expand)
    return Dynamics(M=M, C=C, G=G, H=H, kinetic=kinetic, potential=potential)


def printed_model(sym: RobotSymbols, *, gravity_as_ocr: bool = False) -> Dynamics:
    """Section 4's model in α₁…α₆, as printed in the paper.

    Parameters
    ----------
    sym : RobotSymbols
        The symbols.
    gravity_as_ocr : bool
        When True, use the OCR's cos(q̇₁ + q̇₂) in G instead of the corrected cos(q₁ + q₂);
        only for showing that the checks catch it.

    Returns
    -------
    Dynamics
        M, C, G, H in terms of ``sym.alpha``; the energies are left as 0 (the paper prints none).

    Notes
    -----
    M = [[α₁ + 2α₄cos q₂, α₃ + α₄cos q₂], [α₃ + α₄cos q₂, α₂]],
    C = [[−α₄q̇₂ sin q₂, −α₄(q̇₁ + q̇₂) sin q₂], [α₄q̇₁ sin q₂, 0]],
    G = [α₅g cos q₁ + α₆g cos(q₁ + q₂), α₆g cos(q₁ + q₂)].
    """
    a1, a2, a3, a4, a5, a6 = sym.alpha
    q1, q2 = sym.q
    dq1, dq2 = sym.dq
    g = sym.param("g")
    M = sp.Matrix([[a1 + 2 * a4 * sp.cos(q2), a3 + a4 * sp.cos(q2)],
                   [a3 + a4 * sp.cos(q2), a2]])
    C = sp.Matrix([[-a4 * dq2 * sp.sin(q2), -a4 * (dq1 + dq2) * sp.sin(q2)],
                   [a4 * dq1 * sp.sin(q2), 0]])
    angle = dq1 + dq2 if gravity_as_ocr else q1 + q2
    G = sp.Matrix([a5 * g * sp.cos(q1) + a6 * g * sp.cos(angle), a6 * g * sp.cos(angle)])
    return Dynamics(M=M, C=C, G=G, H=C * sym.dq + G, kinetic=sp.S.Zero, potential=sp.S.Zero)


def alpha_map(sym: RobotSymbols) -> dict[sp.Symbol, sp.Expr]:
    """The map from the physical parameters to α₁…α₆ (docs/paper.md).

    Parameters
    ----------
    sym : RobotSymbols
        The symbols.

    Returns
    -------
    dict
        ``{alpha_i: expression in m, l, lc, I}``.

    Notes
    -----
    α₁ = m₁l_c1² + I₁ + m₂(l₁² + l_c2²) + I₂, α₂ = α₃ = m₂l_c2² + I₂, α₄ = m₂l₁l_c2,
    α₅ = m₁l_c1 + m₂l₁, α₆ = m₂l_c2.
    """
    m1, m2, l1, _l2, lc1, lc2, I1, I2, _g = sym.params
    a = sym.alpha
    return {
        a[0]: m1 * lc1**2 + I1 + m2 * (l1**2 + lc2**2) + I2,
        a[1]: m2 * lc2**2 + I2,
        a[2]: m2 * lc2**2 + I2,
        a[3]: m2 * l1 * lc2,
        a[4]: m1 * lc1 + m2 * l1,
        a[5]: m2 * lc2,
    }


def euler_lagrange_torque(sym: RobotSymbols, dyn: Dynamics) -> sp.Matrix:
    """The torque d/dt(∂L/∂q̇) − ∂L/∂q of the Lagrangian L = T − U of ``dyn``.

    Parameters
    ----------
    sym : RobotSymbols
        The symbols.
    dyn : Dynamics
        Supplies the energies.

    Returns
    -------
    (2, 1) sympy.Matrix
        The Euler–Lagrange torque, a function of q, q̇, q̈.

    Notes
    -----
    The total time derivative is taken by the chain rule through q and q̇.
    """
    lagrangian = dyn.kinetic - dyn.potential
    rows = []
    for i in range(2):
        p_i = sp.diff(lagrangian, sym.dq[i])
        dp_i = sum(sp.diff(p_i, sym.q[j]) * sym.dq[j] + sp.diff(p_i, sym.dq[j]) * sym.ddq[j]
                   for j in range(2))
        rows.append(dp_i - sp.diff(lagrangian, sym.q[i]))
    return sp.Matrix(rows)


def regressor(sym: RobotSymbols, printed: Dynamics) -> sp.Matrix:
    """The regressor Y(q, q̇, q̈) with M q̈ + H = Y α, derived by differentiation.

    Parameters
    ----------
    sym : RobotSymbols
        The symbols.
    printed : Dynamics
        The model in α (:func:`printed_model`).

    Returns
    -------
    (2, 6) sympy.Matrix
        Y = ∂(M q̈ + H)/∂α.

    Notes
    -----
    The identity M q̈ + H = Y α is proved by :func:`check_dynamics`; it holds exactly when
    the model is linear in α.
    """
    torque = printed.M * sym.ddq + printed.H
    return torque.jacobian(sym.alpha).applyfunc(sp.expand)


def check_dynamics(sym: RobotSymbols, dyn: Dynamics, printed: Dynamics) -> list[Check]:
    """Prove the identities of the derived model against itself and the paper.

    Parameters
    ----------
    sym : RobotSymbols
        The symbols.
    dyn : Dynamics
        The model under test, in physical parameters (normally :func:`build_dynamics`).
    printed : Dynamics
        Section 4's model in α (normally :func:`printed_model`).

    Returns
    -------
    list of Check
        One symbolic identity check each: Euler–Lagrange, the printed M, C, G under the
        α map, M = Mᵀ, Ṁ − 2C skew, H = C q̇ + G, the regressor for the printed and the
        derived model.

    Notes
    -----
    Each check is shown by the test suite to fail on a deliberately wrong model.
    """
    sub = alpha_map(sym)
    checks = [
        check_identity(id="dynamics.euler_lagrange", equation="(1)",
                       lhs=dyn.M * sym.ddq + dyn.C * sym.dq + dyn.G,
                       rhs=euler_lagrange_torque(sym, dyn),
                       statement="M q̈ + C q̇ + G = d/dt ∂L/∂q̇ − ∂L/∂q"),
        check_identity(id="dynamics.printed_M", equation="Sec. 4", lhs=dyn.M,
                       rhs=printed.M.subs(sub), statement="derived M = printed M under the α map"),
        check_identity(id="dynamics.printed_C", equation="Sec. 4", lhs=dyn.C,
                       rhs=printed.C.subs(sub), statement="derived C = printed C under the α map"),
        check_identity(id="dynamics.printed_G", equation="Sec. 4", lhs=dyn.G,
                       rhs=printed.G.subs(sub), statement="derived G = printed G under the α map"),
        check_identity(id="dynamics.M_symmetric", equation="(1)", lhs=dyn.M, rhs=dyn.M.T,
                       statement="M = Mᵀ"),
    ]
    M_dot = sum((dyn.M.diff(sym.q[i]) * sym.dq[i] for i in range(2)), sp.zeros(2, 2))
    skew = M_dot - 2 * dyn.C
    checks.append(check_identity(id="dynamics.skew_symmetry", equation="(1)", lhs=skew + skew.T,
                                 rhs=sp.zeros(2, 2),
                                 statement="Ṁ − 2C is skew-symmetric: (Ṁ − 2C) + (Ṁ − 2C)ᵀ = 0"))
    checks.append(check_identity(id="dynamics.H_definition", equation="(1)", lhs=dyn.H,
                                 rhs=dyn.C * sym.dq + dyn.G, statement="H = C q̇ + G"))
    Y = regressor(sym, printed)
    checks.append(check_identity(
        id="dynamics.regressor_printed", equation="Sec. 4",
        lhs=printed.M * sym.ddq + printed.H, rhs=Y * sym.alpha,
        statement="printed M q̈ + H = Y(q, q̇, q̈) α (linear in α)"))
    checks.append(check_identity(
        id="dynamics.regressor_derived", equation="Sec. 4",
        lhs=dyn.M * sym.ddq + dyn.H, rhs=Y * sym.alpha.subs(sub),
        statement="derived M q̈ + H = Y(q, q̇, q̈) α(m, l, l_c, I)"))
    return checks


@cached(maxsize=1)
def _derived() -> tuple[RobotSymbols, Dynamics]:
    sym = robot_symbols()
    return sym, build_dynamics(sym)



@cached(maxsize=1)
def model_functions() -> ModelFunctions:
    """Build the numeric model functions once from the derived symbolic model.

    Returns
    -------
    ModelFunctions
        Cached: the same objects on every call.

    Notes
    -----
    M⁻¹ is the closed-form inverse of the 2 × 2 M (adjugate over determinant), so that the
    generated C code contains no linear solver.
    """
    sym, dyn = _derived()
    q, dq = ca.SX.sym("q", 2), ca.SX.sym("dq", 2)
    tau, tau_d = ca.SX.sym("tau", 2), ca.SX.sym("tau_d", 2)
    p = ca.SX.sym("p", len(PARAM_NAMES))
    symbols = {sym.q[i]: q[i] for i in range(2)}
    symbols.update({sym.dq[i]: dq[i] for i in range(2)})
    symbols.update({s: p[i] for i, s in enumerate(sym.params)})
    M = matrix_to_casadi(dyn.M, symbols)
    C = matrix_to_casadi(dyn.C, symbols)
    G = matrix_to_casadi(dyn.G, symbols)
    H = C @ dq + G
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    M_inv = ca.vertcat(ca.horzcat(M[1, 1], -M[0, 1]), ca.horzcat(-M[1, 0], M[0, 0])) / det
    ddq = M_inv @ (tau - H - tau_d)
    return ModelFunctions(
        M=ca.Function("flnn_dynamics_M", [q, p], [M], ["q", "p"], ["M"]),
        C=ca.Function("flnn_dynamics_C", [q, dq, p], [C], ["q", "dq", "p"], ["C"]),
        G=ca.Function("flnn_dynamics_G", [q, p], [G], ["q", "p"], ["G"]),
        H=ca.Function("flnn_dynamics_H", [q, dq, p], [H], ["q", "dq", "p"], ["H"]),
        M_inv=ca.Function("flnn_dynamics_M_inv", [q, p], [M_inv], ["q", "p"], ["M_inv"]),
        forward=ca.Function("flnn_dynamics_forward", [q, dq, tau, tau_d, p], [ddq],
                            ["q", "dq", "tau", "tau_d", "p"], ["ddq"]),
    )


def derived_model() -> tuple[RobotSymbols, Dynamics]:
    """Return the (cached) symbols and derived model.

    Returns
    -------
    (RobotSymbols, Dynamics)
        From :func:`robot_symbols` and :func:`build_dynamics`.

    Notes
    -----
    Derived once per process; later stages share it.
    """
    return _derived()


__all__.append("derived_model")


@cached(maxsize=1)
def paper_model() -> RobotModel:
    """The paper's planar two-link arm as a :class:`~flnn_sym.model.base.RobotModel`.

    Returns
    -------
    RobotModel
        Joints ``q1``, ``q2`` (revolute), p in :data:`flnn_sym.scenario.PARAM_NAMES` order,
        M depending on q₂ only, the functions of :func:`model_functions`.

    Notes
    -----
    ``default_params`` is the paper's true arm of Section 4 (the default scenario's
    ``robot_true``); a scenario supplies its own nominal arm, true arm and box.
    """
    from ..scenario import load_scenario  # the packaged scenario holds the paper's numbers

    true_arm = load_scenario().robot_true.vector()
    return RobotModel(
        name="paper", source="the planar two-link arm of Section 4: SymPy Lagrangian, "
        "Christoffel C, proved against the printed α model (flnn_sym.model.paper)",
        joints=("q1", "q2"), joint_types=("revolute", "revolute"), param_names=PARAM_NAMES,
        default_params=tuple(float(v) for v in true_arm), configuration=(1,),
        functions=model_functions())
