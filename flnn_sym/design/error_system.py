"""The error system (3), (5) and its state-space form (9): A, B and the Lyapunov matrix P.

Stage 3 of the pipeline, after :mod:`flnn_sym.model.paper` and :mod:`flnn_sym.certify.inertia`.

Symbolic half. From the plant (1), M q̈ + H + τ_d = τ, with ζ = q̈_d − k_v ė − k_p e,
:func:`check_computed_torque` proves that the law (2) gives (3), :func:`check_error_system`
that the nominal law (4) gives (5) with f = M⁻¹[ΔMζ + ΔH − τ_d], and :func:`check_state_space`
that the FLNN law (8) gives the state-space form (9) with ε := f − Wᵀφ. M, M₀ are generic
symmetric invertible 2 × 2 matrices and H, H₀, τ_d generic vectors (their values at the
current state), so the proofs hold for every arm; :func:`check_error_system_model` repeats
(5) and (9) numerically on the derived two-link model with the true and the nominal arm.

With x = [e; ė] and the gains k_p, k_v,

    A = [[0, I], [−k_p I, −k_v I]],   B = [0; I],   AᵀP + PA = −Q.

:func:`lyapunov_closed_form` solves the Lyapunov equation for Q = q·I in closed form; the
numeric A, B and P (:func:`flnn_sym.design.lyapunov_design.lyapunov_design`) have their own module,
and :func:`check_lyapunov_solution` checks that P against SciPy, against the exact rational
solution and against the closed form.

The provers it uses (an exact zero test in a field of rational functions, inequalities
proved from non-negative certificates) live in :mod:`flnn_sym.derivation.checks`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import sympy as sp

from ..derivation.checks import (
    Check,
    check_identity,
    format_residual,
    is_manifestly_positive,
)
from ..scenario import LYAP_RTOL
from .lyapunov_design import LyapunovDesign

__all__ = [
    "SAMPLED_RTOL",
    "ErrorSymbols",
    "error_symbols",
    "inverse_2x2",
    "zeta",
    "perfect_torque",
    "nominal_torque",
    "flnn_torque",
    "plant_error_acceleration",
    "model_error",
    "model_error_ocr",
    "symbolic_state_matrices",
    "state_space_rhs",
    "check_computed_torque",
    "check_error_system",
    "check_model_error_erratum",
    "check_state_space",
    "lyapunov_closed_form",
    "closed_form_invariants",
    "check_lyapunov_closed_form",
    "exact_lyapunov_solution",
    "check_lyapunov_solution",
    "check_hurwitz",
    "check_error_system_model",
]

SAMPLED_RTOL = 1e-10
"""Relative tolerance of a sampled identity (used only where a symbolic proof is out of reach)."""


# --------------------------------------------------------------------------- symbols
@dataclass(frozen=True)
class ErrorSymbols:
    """Symbols of the error-system derivation.

    Parameters
    ----------
    e, de : (2, 1) sympy.Matrix
        Tracking error e = q − q_d and its rate ė.
    q_d, dq_d, ddq_d : (2, 1) sympy.Matrix
        Desired position, velocity and acceleration.
    kp, kv : sympy.Symbol
        Positive gains of (2)–(5).
    M, M0 : (2, 2) sympy.Matrix
        Generic symmetric inertia matrices of the arm and of the nominal model, at the
        current q.
    H, H0 : (2, 1) sympy.Matrix
        Generic H(q, q̇) and H₀(q, q̇) at the current state.
    tau_d : (2, 1) sympy.Matrix
        Disturbance.
    W, W_hat : (N, 2) sympy.Matrix
        Ideal and estimated output weights of the FLNN (6).
    phi : (N, 1) sympy.Matrix
        Activations φ(p).
    u_c : (2, 1) sympy.Matrix
        Robustifying term, generic.

    Notes
    -----
    M and H are generic, not the two-link model: the identities of (3), (5) and (9) hold for
    any invertible M, so proving them for generic entries proves them for every arm.
    """

    e: sp.Matrix
    de: sp.Matrix
    q_d: sp.Matrix
    dq_d: sp.Matrix
    ddq_d: sp.Matrix
    kp: sp.Symbol
    kv: sp.Symbol
    M: sp.Matrix
    M0: sp.Matrix
    H: sp.Matrix
    H0: sp.Matrix
    tau_d: sp.Matrix
    W: sp.Matrix
    W_hat: sp.Matrix
    phi: sp.Matrix
    u_c: sp.Matrix

    @property
    def x(self) -> sp.Matrix:
        """(4, 1) sympy.Matrix : the state x = [e; ė] of (9)."""
        return sp.Matrix.vstack(self.e, self.de)


def _vector(name: str, n: int) -> sp.Matrix:
    return sp.Matrix([sp.Symbol(f"{name}_{i + 1}", real=True) for i in range(n)])


def _symmetric(name: str, n: int) -> sp.Matrix:
    return sp.Matrix(n, n, lambda i, j: sp.Symbol(f"{name}_{min(i, j) + 1}{max(i, j) + 1}",
                                                  real=True))


def _matrix(name: str, rows: int, cols: int) -> sp.Matrix:
    return sp.Matrix(rows, cols, lambda i, j: sp.Symbol(f"{name}_{i + 1}{j + 1}", real=True))


def error_symbols(neurons: int = 9) -> ErrorSymbols:
    """Create the symbols of the error-system derivation.

    Parameters
    ----------
    neurons : int
        N, the number of hidden neurons (the paper's is 9).

    Returns
    -------
    ErrorSymbols
        Real symbols; k_p, k_v positive.

    Notes
    -----
    A pure factory: every call returns equal symbols.
    """
    return ErrorSymbols(
        e=_vector("e", 2), de=_vector("edot", 2), q_d=_vector("qd", 2),
        dq_d=_vector("qddot", 2), ddq_d=_vector("qdddot", 2),
        kp=sp.Symbol("k_p", positive=True), kv=sp.Symbol("k_v", positive=True),
        M=_symmetric("M", 2), M0=_symmetric("M0", 2), H=_vector("H", 2), H0=_vector("H0", 2),
        tau_d=_vector("taud", 2), W=_matrix("W", neurons, 2), W_hat=_matrix("What", neurons, 2),
        phi=_vector("phi", neurons), u_c=_vector("uc", 2),
    )


def inverse_2x2(M: sp.Matrix) -> sp.Matrix:
    """The inverse of a 2 × 2 matrix as adjugate over determinant.

    Parameters
    ----------
    M : (2, 2) sympy.Matrix
        Invertible.

    Returns
    -------
    (2, 2) sympy.Matrix
        M⁻¹ = [[M₂₂, −M₁₂], [−M₂₁, M₁₁]] / det M.

    Notes
    -----
    Closed form, so that identities with M⁻¹ stay rational functions of the entries.
    """
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    return sp.Matrix([[M[1, 1], -M[0, 1]], [-M[1, 0], M[0, 0]]]) / det


def zeta(s: ErrorSymbols) -> sp.Matrix:
    """ζ = q̈_d − k_v ė − k_p e of (4).

    Parameters
    ----------
    s : ErrorSymbols
        The symbols.

    Returns
    -------
    (2, 1) sympy.Matrix
        ζ.

    Notes
    -----
    The commanded acceleration of the computed-torque law, eqs. (2), (4), (8).
    """
    return s.ddq_d - s.kv * s.de - s.kp * s.e


def perfect_torque(s: ErrorSymbols) -> sp.Matrix:
    """The computed-torque law (2) on the exact model: τ = Mζ + H + τ_d.

    Parameters
    ----------
    s : ErrorSymbols
        The symbols.

    Returns
    -------
    (2, 1) sympy.Matrix
        τ.

    Notes
    -----
    Needs the exact M, H and τ_d; it is the reference the nominal law (4) falls short of.
    """
    return s.M * zeta(s) + s.H + s.tau_d


def nominal_torque(s: ErrorSymbols) -> sp.Matrix:
    """The computed-torque law (4) on the nominal model: τ = M₀ζ + H₀.

    Parameters
    ----------
    s : ErrorSymbols
        The symbols.

    Returns
    -------
    (2, 1) sympy.Matrix
        τ.

    Notes
    -----
    Eq. (4).
    """
    return s.M0 * zeta(s) + s.H0


def flnn_torque(s: ErrorSymbols) -> sp.Matrix:
    """The FLNN law (8): τ = M₀ζ + H₀ − f̂ + u_c with f̂ = Ŵᵀφ of (6).

    Parameters
    ----------
    s : ErrorSymbols
        The symbols.

    Returns
    -------
    (2, 1) sympy.Matrix
        τ.

    Notes
    -----
    Eqs. (6), (8); u_c is left generic here (its forms are (10) and (25)).
    """
    return nominal_torque(s) - s.W_hat.T * s.phi + s.u_c


def plant_error_acceleration(s: ErrorSymbols, tau: sp.Matrix) -> sp.Matrix:
    """ë of the plant (1) under the torque ``tau``: ë = M⁻¹(τ − H − τ_d) − q̈_d.

    Parameters
    ----------
    s : ErrorSymbols
        The symbols.
    tau : (2, 1) sympy.Matrix
        The applied torque.

    Returns
    -------
    (2, 1) sympy.Matrix
        ë = q̈ − q̈_d.

    Notes
    -----
    Eq. (1) solved for q̈, with M⁻¹ from :func:`inverse_2x2`.
    """
    return inverse_2x2(s.M) * (tau - s.H - s.tau_d) - s.ddq_d


def model_error(s: ErrorSymbols) -> sp.Matrix:
    """f(x) of (5): M⁻¹[ΔMζ + ΔH − τ_d] with ΔM = M₀ − M, ΔH = H₀ − H.

    Parameters
    ----------
    s : ErrorSymbols
        The symbols.

    Returns
    -------
    (2, 1) sympy.Matrix
        f.

    Notes
    -----
    The reading of docs/paper.md: the bracket closes after τ_d (see :func:`model_error_ocr`).
    """
    return inverse_2x2(s.M) * ((s.M0 - s.M) * zeta(s) + (s.H0 - s.H) - s.tau_d)


def model_error_ocr(s: ErrorSymbols) -> sp.Matrix:
    """The OCR's f(x) = M⁻¹[ΔMζ] + ΔH − τ_d, with the bracket closed too early.

    Parameters
    ----------
    s : ErrorSymbols
        The symbols.

    Returns
    -------
    (2, 1) sympy.Matrix
        The OCR reading.

    Notes
    -----
    Kept only to show that it is not the right-hand side of (5): it differs from
    :func:`model_error` by (M⁻¹ − I)(ΔH − τ_d).
    """
    return inverse_2x2(s.M) * (s.M0 - s.M) * zeta(s) + (s.H0 - s.H) - s.tau_d


def symbolic_state_matrices(kp: sp.Expr, kv: sp.Expr) -> tuple[sp.Matrix, sp.Matrix]:
    """A and B of (9) as SymPy matrices.

    Parameters
    ----------
    kp, kv : sympy expression
        The gains (symbols or exact numbers).

    Returns
    -------
    A : (4, 4) sympy.Matrix
        [[0, I], [−k_p I, −k_v I]].
    B : (4, 2) sympy.Matrix
        [0; I].

    Notes
    -----
    Eq. (9); the numeric twin is :func:`state_matrices`.
    """
    eye, zero = sp.eye(2), sp.zeros(2, 2)
    A = sp.Matrix(sp.BlockMatrix([[zero, eye], [-kp * eye, -kv * eye]]))
    B = sp.Matrix.vstack(zero, eye)
    return A, B


def state_space_rhs(s: ErrorSymbols, A: sp.Matrix, B: sp.Matrix,
                    f: sp.Matrix | None = None) -> sp.Matrix:
    """The right-hand side of (9): Ax + B(W̃ᵀφ + ε) + B(I − M⁻¹)Ŵᵀφ + BM⁻¹u_c.

    Parameters
    ----------
    s : ErrorSymbols
        The symbols.
    A : (4, 4) sympy.Matrix
        State matrix.
    B : (4, 2) sympy.Matrix
        Input matrix.
    f : (2, 1) sympy.Matrix or None
        The model error that defines ε := f − Wᵀφ; None means :func:`model_error`.

    Returns
    -------
    (4, 1) sympy.Matrix
        ẋ of (9).

    Notes
    -----
    W̃ = W − Ŵ. The reconstruction error ε is *defined* by (7), ε := f − Wᵀφ, for any
    constant W; (9) is then exact, with no approximation.
    """
    f = model_error(s) if f is None else f
    M_inv = inverse_2x2(s.M)
    W_tilde = s.W - s.W_hat
    epsilon = f - s.W.T * s.phi
    g = s.W_hat.T * s.phi
    return A * s.x + B * (W_tilde.T * s.phi + epsilon) + B * (sp.eye(2) - M_inv) * g \
        + B * M_inv * s.u_c


# --------------------------------------------------------------------------- symbolic checks
def check_computed_torque(s: ErrorSymbols) -> Check:
    """Prove that the law (2) on the exact model gives (3).

    Parameters
    ----------
    s : ErrorSymbols
        The symbols.

    Returns
    -------
    Check
        ``error_system.eq3``: ë + k_v ė + k_p e = 0 for τ = Mζ + H + τ_d.

    Notes
    -----
    ë is computed from the plant (1), never assumed.
    """
    edd = plant_error_acceleration(s, perfect_torque(s))
    return check_identity(id="error_system.eq3", equation="(2), (3)",
                                lhs=edd + s.kv * s.de + s.kp * s.e, rhs=sp.zeros(2, 1),
                                statement="(1) with τ = M(q̈_d − k_v ė − k_p e) + H + τ_d gives "
                                          "ë + k_v ė + k_p e = 0")


def check_error_system(s: ErrorSymbols, f: sp.Matrix) -> Check:
    """Prove that the nominal law (4) gives the error system (5) with the model error ``f``.

    Parameters
    ----------
    s : ErrorSymbols
        The symbols.
    f : (2, 1) sympy.Matrix
        The claimed right-hand side of (5) (normally :func:`model_error`).

    Returns
    -------
    Check
        ``error_system.eq5``: ë + k_v ė + k_p e = f for τ = M₀ζ + H₀.

    Notes
    -----
    The test suite shows that the OCR's f (:func:`model_error_ocr`) fails it.
    """
    edd = plant_error_acceleration(s, nominal_torque(s))
    return check_identity(id="error_system.eq5", equation="(4), (5)",
                                lhs=edd + s.kv * s.de + s.kp * s.e, rhs=f,
                                statement="(1) with τ = M₀ζ + H₀ gives ë + k_v ė + k_p e = "
                                          "M⁻¹[ΔMζ + ΔH − τ_d]")


def check_model_error_erratum(s: ErrorSymbols, f: sp.Matrix, f_ocr: sp.Matrix) -> Check:
    """Prove how the OCR's f(x) differs from (5): f − f_OCR = (M⁻¹ − I)(ΔH − τ_d).

    Parameters
    ----------
    s : ErrorSymbols
        The symbols.
    f : (2, 1) sympy.Matrix
        f as docs/paper.md reads (5) (normally :func:`model_error`).
    f_ocr : (2, 1) sympy.Matrix
        The OCR reading (normally :func:`model_error_ocr`).

    Returns
    -------
    Check
        ``error_system.f_ocr_erratum``.

    Notes
    -----
    The difference vanishes only when (M⁻¹ − I)(ΔH − τ_d) = 0, i.e. in general only for
    M = I, so the OCR bracket cannot be what (5) means.
    """
    difference = (inverse_2x2(s.M) - sp.eye(2)) * (s.H0 - s.H - s.tau_d)
    return check_identity(id="error_system.f_ocr_erratum", equation="(5)",
                                lhs=f - f_ocr, rhs=difference,
                                statement="f − f_OCR = (M⁻¹ − I)(ΔH − τ_d), not 0 unless M = I")


def check_state_space(s: ErrorSymbols, A: sp.Matrix, B: sp.Matrix,
                      f: sp.Matrix | None = None) -> Check:
    """Prove that the FLNN law (8) gives the state-space form (9).

    Parameters
    ----------
    s : ErrorSymbols
        The symbols.
    A : (4, 4) sympy.Matrix
        Claimed state matrix (normally :func:`symbolic_state_matrices`).
    B : (4, 2) sympy.Matrix
        Claimed input matrix.
    f : (2, 1) sympy.Matrix or None
        Model error defining ε := f − Wᵀφ; None means (5).

    Returns
    -------
    Check
        ``error_system.eq9``: [ė; ë] from (1) under (8) equals the right-hand side of (9).

    Notes
    -----
    Substituting (8) into (1) gives q̈ = M⁻¹[M₀ζ + H₀ − Ŵᵀφ + u_c − H − τ_d]
    = ζ + f − M⁻¹Ŵᵀφ + M⁻¹u_c, so ë = −k_v ė − k_p e + f − M⁻¹Ŵᵀφ + M⁻¹u_c; with
    f = Wᵀφ + ε this is (9) exactly, for the f of (5).
    """
    edd = plant_error_acceleration(s, flnn_torque(s))
    x_dot = sp.Matrix.vstack(s.de, edd)
    return check_identity(id="error_system.eq9", equation="(8), (9)", lhs=x_dot,
                                rhs=state_space_rhs(s, A, B, f),
                                statement="(1) with τ = M₀ζ + H₀ − Ŵᵀφ + u_c gives ẋ = Ax + "
                                          "B(W̃ᵀφ + ε) + B(I − M⁻¹)Ŵᵀφ + BM⁻¹u_c, "
                                          "ε := f − Wᵀφ")


# --------------------------------------------------------------------------- P in closed form
def lyapunov_closed_form(kp: sp.Expr, kv: sp.Expr, q: sp.Expr) -> sp.Matrix:
    """P solving AᵀP + PA = −qI for A of (9), in closed form.

    Parameters
    ----------
    kp, kv : sympy expression
        Positive gains.
    q : sympy expression
        Q = q·I₄, q > 0.

    Returns
    -------
    (4, 4) sympy.Matrix
        P = P₂ ⊗ I₂ with P₂ = [[p₁₁, p₁₂], [p₁₂, p₂₂]],
        p₁₂ = q/(2k_p), p₂₂ = q(k_p + 1)/(2k_p k_v), p₁₁ = q(k_p + 1)/(2k_v) + q k_v/(2k_p).

    Notes
    -----
    A = A₂ ⊗ I₂ with A₂ = [[0, 1], [−k_p, −k_v]], so P = P₂ ⊗ I₂ where P₂ solves the 2 × 2
    equation A₂ᵀP₂ + P₂A₂ = −qI₂; SymPy solves those three linear equations here.
    :func:`check_lyapunov_closed_form` proves the 4 × 4 equation.
    """
    p11, p12, p22 = sp.symbols("p11 p12 p22")
    P2 = sp.Matrix([[p11, p12], [p12, p22]])
    A2 = sp.Matrix([[0, 1], [-kp, -kv]])
    equations = A2.T * P2 + P2 * A2 + q * sp.eye(2)
    solution = sp.solve([equations[0, 0], equations[0, 1], equations[1, 1]], [p11, p12, p22],
                        dict=True)[0]
    P2 = P2.subs(solution).applyfunc(sp.factor)
    return sp.Matrix(sp.kronecker_product(P2, sp.eye(2)))


def closed_form_invariants(P: sp.Matrix) -> dict[str, sp.Expr]:
    """λ_min(P), λ_max(P) and ‖PB‖_F of the closed-form P.

    Parameters
    ----------
    P : (4, 4) sympy.Matrix
        P₂ ⊗ I₂ from :func:`lyapunov_closed_form`.

    Returns
    -------
    dict of str to sympy expression
        ``lam_min_P``, ``lam_max_P`` = (t ∓ √(t² − 4d))/2 with t = p₁₁ + p₂₂,
        d = p₁₁p₂₂ − p₁₂², and ``PB_norm`` = √(2(p₁₂² + p₂₂²)).

    Notes
    -----
    The eigenvalues of P₂ ⊗ I₂ are those of P₂, each twice; PB = [p₁₂I; p₂₂I].
    """
    p11, p12, p22 = P[0, 0], P[0, 2], P[2, 2]
    t, d = p11 + p22, p11 * p22 - p12**2
    root = sp.sqrt(t**2 - 4 * d)
    return {"lam_min_P": (t - root) / 2, "lam_max_P": (t + root) / 2,
            "PB_norm": sp.sqrt(2 * (p12**2 + p22**2))}


def _leading_minors(P: sp.Matrix) -> list[sp.Expr]:
    return [sp.factor(P[:k, :k].det()) for k in range(1, P.shape[0] + 1)]


def check_lyapunov_closed_form(A: sp.Matrix, P: sp.Matrix, q: sp.Expr) -> list[Check]:
    """Prove that ``P`` solves AᵀP + PA = −qI and is positive definite.

    Parameters
    ----------
    A : (4, 4) sympy.Matrix
        State matrix of (9), symbolic in k_p, k_v.
    P : (4, 4) sympy.Matrix
        Claimed solution (normally :func:`lyapunov_closed_form`).
    q : sympy expression
        Q = q·I₄.

    Returns
    -------
    list of Check
        ``error_system.P_closed_form`` (identity) and
        ``error_system.P_closed_form_positive_definite`` (Sylvester's criterion: every
        leading principal minor, factored, is manifestly positive for k_p, k_v, q > 0).

    Notes
    -----
    The minors are p₁₁, p₁₁², p₁₁·det P₂, (det P₂)²; det P₂ =
    q²(k_p(k_p + 1)² + k_p k_v²)/(4k_p²k_v²).
    """
    checks = [check_identity(id="error_system.P_closed_form", equation="(10)",
                                   lhs=A.T * P + P * A, rhs=-q * sp.eye(4),
                                   statement="AᵀP + PA = −qI for the closed-form P")]
    minors = _leading_minors(P)
    ok = all(P[i, j] == P[j, i] for i in range(4) for j in range(4)) and \
        all(is_manifestly_positive(m) for m in minors)
    checks.append(Check("error_system.P_closed_form_positive_definite", "(10)", "inequality",
                        "symbolic", ok,
                        "P = Pᵀ and its four leading principal minors, factored, are manifestly "
                        "positive for k_p, k_v, q > 0 (Sylvester's criterion)" if ok else
                        "a leading principal minor of P is not manifestly positive"))
    return checks


# --------------------------------------------------------------------------- numeric P


def _exact(value: float) -> sp.Rational:
    return sp.Rational(float(value))


def exact_lyapunov_solution(A: np.ndarray, Q: np.ndarray) -> sp.Matrix:
    """The exact rational solution of AᵀP + PA = −Q for float data.

    Parameters
    ----------
    A : (n, n) ndarray
        State matrix.
    Q : (n, n) ndarray
        Symmetric right-hand side.

    Returns
    -------
    (n, n) sympy.Matrix
        P with rational entries, for A and Q read exactly as the binary floats they are.

    Raises
    ------
    ValueError
        When the Lyapunov operator is singular (A has eigenvalues λᵢ + λⱼ = 0).

    Notes
    -----
    The equation is vectorised, (I ⊗ Aᵀ + Aᵀ ⊗ I) vec P = −vec Q, and solved by exact
    Gaussian elimination, independently of python-control and SciPy.
    """
    n = A.shape[0]
    A_exact = sp.Matrix(n, n, lambda i, j: _exact(A[i, j]))
    Q_exact = sp.Matrix(n, n, lambda i, j: _exact(Q[i, j]))
    operator = sp.kronecker_product(sp.eye(n), A_exact.T) + \
        sp.kronecker_product(A_exact.T, sp.eye(n))
    if operator.rank() < n * n:
        raise ValueError("the Lyapunov operator is singular")
    vec = operator.LUsolve(-Q_exact.T.reshape(n * n, 1))
    return vec.reshape(n, n).T


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def check_lyapunov_solution(A: np.ndarray, Q: np.ndarray, P: np.ndarray) -> list[Check]:
    """Check a numeric P against the Lyapunov equation, SciPy, exact arithmetic and (for
    Q = qI) the closed form.

    Parameters
    ----------
    A : (4, 4) ndarray
        State matrix of (9).
    Q : (4, 4) ndarray
        Symmetric positive definite.
    P : (4, 4) ndarray
        Claimed solution (normally from :func:`solve_lyapunov`, python-control).

    Returns
    -------
    list of Check
        ``error_system.P_residual`` (‖AᵀP + PA + Q‖_F/‖Q‖_F), ``error_system.P_scipy``
        (vs ``scipy.linalg.solve_continuous_lyapunov``), ``error_system.P_exact`` (vs the
        exact rational solution), ``error_system.P_exact_positive_definite`` (its leading
        principal minors, exact rationals, are positive) and, when Q = qI,
        ``error_system.P_closed_form_numeric``; each relative error <= :data:`LYAP_RTOL`.

    Notes
    -----
    The numeric checks evaluate at the single design point; their method is ``sampled``
    (floating point), the exact ones ``symbolic``.
    """
    checks = []
    residual = float(np.linalg.norm(A.T @ P + P @ A + Q) / np.linalg.norm(Q))
    checks.append(Check("error_system.P_residual", "(10)", "identity", "sampled",
                        residual <= LYAP_RTOL,
                        f"‖AᵀP + PA + Q‖_F/‖Q‖_F {format_residual(residual)} (tolerance "
                        f"{LYAP_RTOL:.0e}; P from python-control lyap)"))
    P_scipy = scipy.linalg.solve_continuous_lyapunov(A.T, -Q)
    rel = _relative(P, P_scipy)
    checks.append(Check("error_system.P_scipy", "(10)", "identity", "sampled", rel <= LYAP_RTOL,
                        f"‖P − P_SciPy‖_F/‖P_SciPy‖_F {format_residual(rel)} (tolerance "
                        f"{LYAP_RTOL:.0e})"))
    P_exact = exact_lyapunov_solution(A, Q)
    P_exact_float = np.array(P_exact.evalf(30).tolist(), dtype=float)
    rel = _relative(P, P_exact_float)
    checks.append(Check("error_system.P_exact", "(10)", "identity", "sampled", rel <= LYAP_RTOL,
                        f"‖P − P_exact‖_F/‖P_exact‖_F {format_residual(rel)} against the exact "
                        f"rational solution (tolerance {LYAP_RTOL:.0e})"))
    minors = _leading_minors(P_exact)
    ok = bool(P_exact == P_exact.T and all(m > 0 for m in minors))
    checks.append(Check("error_system.P_exact_positive_definite", "(10)", "inequality",
                        "symbolic", ok,
                        "the exact rational P is symmetric with positive leading principal "
                        "minors (Sylvester), so P ≻ 0" if ok else
                        "the exact rational P is not positive definite"))
    q = float(Q[0, 0])
    if np.array_equal(Q, q * np.eye(4)) and np.array_equal(A[:2], np.hstack(
            [np.zeros((2, 2)), np.eye(2)])):
        kp, kv = -A[2, 0], -A[2, 2]
        closed = lyapunov_closed_form(_exact(kp), _exact(kv), _exact(q))
        closed_float = np.array(closed.evalf(30).tolist(), dtype=float)
        rel = _relative(P, closed_float)
        checks.append(Check("error_system.P_closed_form_numeric", "(10)", "identity", "sampled",
                            rel <= LYAP_RTOL,
                            f"‖P − P_closed‖_F/‖P_closed‖_F {format_residual(rel)} for Q = "
                            f"{q:g}·I (tolerance {LYAP_RTOL:.0e})"))
    return checks


def check_hurwitz(A_symbolic: sp.Matrix, gain_symbols: tuple[sp.Symbol, sp.Symbol],
                  design: LyapunovDesign, kp: float, kv: float) -> list[Check]:
    """Check that A of (9) is Hurwitz: its characteristic polynomial and the scenario's roots.

    Parameters
    ----------
    A_symbolic : (4, 4) sympy.Matrix
        A in the symbols k_p, k_v (normally :func:`symbolic_state_matrices`).
    gain_symbols : (sympy.Symbol, sympy.Symbol)
        The symbols k_p, k_v that ``A_symbolic`` is written in.
    design : LyapunovDesign
        The numeric design (supplies the numeric eigenvalues).
    kp, kv : float
        The scenario's gains.

    Returns
    -------
    list of Check
        ``error_system.A_charpoly``: det(sI − A) = (s² + k_v s + k_p)², symbolic;
        ``error_system.A_hurwitz``: for the scenario's gains the exact roots
        (−k_v ± √(k_v² − 4k_p))/2 have negative real parts, and so do the numeric eigenvalues.

    Notes
    -----
    By Routh–Hurwitz a monic quadratic is Hurwitz exactly when both coefficients are
    positive; the scenario enforces k_p, k_v > 0, so a failure here means the matrix is wrong.
    """
    s_var = sp.Symbol("s")
    charpoly = (s_var * sp.eye(4) - A_symbolic).det()
    kp_sym, kv_sym = gain_symbols
    checks = [check_identity(id="error_system.A_charpoly", equation="(9)", lhs=charpoly,
                                   rhs=(s_var**2 + kv_sym * s_var + kp_sym)**2,
                                   statement="det(sI − A) = (s² + k_v s + k_p)²")]
    kp_e, kv_e = _exact(kp), _exact(kv)
    roots = [(-kv_e + sign * sp.sqrt(kv_e**2 - 4 * kp_e)) / 2 for sign in (1, -1)]
    exact_ok = all(sp.re(r).is_negative for r in roots)
    numeric_ok = bool(np.all(design.eig_A.real < 0))
    worst = max(float(sp.re(r)) for r in roots)
    checks.append(Check("error_system.A_hurwitz", "(9)", "bound", "symbolic",
                        exact_ok and numeric_ok,
                        f"A is Hurwitz: largest real part of an eigenvalue {worst:.10g} < 0 "
                        f"(exact roots of s² + {kv:g}s + {kp:g}; numeric eigenvalues agree)"
                        if exact_ok and numeric_ok else
                        f"A is not Hurwitz: largest real part {worst:.10g} (exact), numeric "
                        f"{design.eig_A.real.max():.10g}"))
    return checks


# --------------------------------------------------------------------------- sampled model check
def check_error_system_model(*, p_true: np.ndarray, p_nominal: np.ndarray, kp: float, kv: float,
                             A: np.ndarray, B: np.ndarray, neurons: int = 9,
                             samples: int = 1000, seed: int = 0) -> list[Check]:
    """Check (5) and (9) on the derived two-link model at seeded random states.

    Parameters
    ----------
    p_true, p_nominal : (9,) ndarray
        Parameter vectors of the true arm (1) and the nominal model (4).
    kp, kv : float
        Gains.
    A : (4, 4) ndarray
        State matrix of (9) under test.
    B : (4, 2) ndarray
        Input matrix of (9) under test.
    neurons : int
        N.
    samples : int
        Number of random points (>= 1000 for the project's sampled checks).
    seed : int
        Seed of :func:`numpy.random.default_rng`.

    Returns
    -------
    list of Check
        ``error_system.eq5_model_sampled`` and ``error_system.eq9_model_sampled``; the
        relative residual (to the sum of the magnitudes of the terms) must stay below
        :data:`SAMPLED_RTOL`.

    Notes
    -----
    Independent of the symbolic proof: q̈ comes from the CasADi forward dynamics
    (:func:`flnn_sym.model.paper.model_functions`) with the true arm, τ from (4) or (8) with the
    nominal arm, and f from (5) with M, H, M⁻¹ of both arms.
    """
    from ..model.paper import model_functions

    fns = model_functions()
    rng = np.random.default_rng(seed)
    n = samples
    q = rng.uniform(-np.pi, np.pi, (2, n))
    dq = rng.normal(0.0, 2.0, (2, n))
    q_d = rng.uniform(-np.pi, np.pi, (2, n))
    dq_d = rng.normal(0.0, 1.0, (2, n))
    ddq_d = rng.normal(0.0, 1.0, (2, n))
    tau_d = rng.normal(0.0, 2.0, (2, n))
    W = rng.normal(0.0, 1.0, (n, neurons, 2))
    W_hat = rng.normal(0.0, 1.0, (n, neurons, 2))
    phi = rng.uniform(0.0, 1.0, (n, neurons))
    u_c = rng.normal(0.0, 1.0, (2, n))
    e, de = q - q_d, dq - dq_d
    zeta_v = ddq_d - kv * de - kp * e
    pt = np.tile(np.asarray(p_true, dtype=float).reshape(-1, 1), (1, n))
    pn = np.tile(np.asarray(p_nominal, dtype=float).reshape(-1, 1), (1, n))

    def mat(fn, *args):
        out = np.array(fn.map(n)(*args))
        return out.reshape(2, n, 2).transpose(1, 0, 2)

    M, M0 = mat(fns.M, q, pt), mat(fns.M, q, pn)
    M_inv = mat(fns.M_inv, q, pt)
    H, H0 = np.array(fns.H.map(n)(q, dq, pt)), np.array(fns.H.map(n)(q, dq, pn))
    ev = np.einsum
    f = ev("kij,jk->ik", M_inv, ev("kij,jk->ik", M0 - M, zeta_v) + H0 - H - tau_d)

    tau4 = ev("kij,jk->ik", M0, zeta_v) + H0
    edd = np.array(fns.forward.map(n)(q, dq, tau4, tau_d, pt)) - ddq_d
    res5 = edd + kv * de + kp * e - f
    scale5 = np.abs(edd) + kv * np.abs(de) + kp * np.abs(e) + np.abs(f)
    rel5 = np.abs(res5) / scale5

    g = ev("knj,kn->jk", W_hat, phi)
    tau8 = tau4 - g + u_c
    edd8 = np.array(fns.forward.map(n)(q, dq, tau8, tau_d, pt)) - ddq_d
    x = np.vstack([e, de])
    x_dot = np.vstack([de, edd8])
    W_tilde_phi = ev("knj,kn->jk", W - W_hat, phi)
    epsilon = f - ev("knj,kn->jk", W, phi)
    v = W_tilde_phi + epsilon + g - ev("kij,jk->ik", M_inv, g) + ev("kij,jk->ik", M_inv, u_c)
    rhs9 = A @ x + B @ v
    res9 = x_dot - rhs9
    scale9 = np.abs(A) @ np.abs(x) + np.abs(B) @ (np.abs(W_tilde_phi) + np.abs(epsilon)
                                                  + np.abs(g) + np.abs(u_c) + np.abs(v)) \
        + np.abs(x_dot)
    rel9 = np.abs(res9) / scale9
    checks = []
    for cid, eq, rel, text in (
            ("error_system.eq5_model_sampled", "(5)", rel5,
             "two-link model, true vs nominal arm: ë + k_v ė + k_p e = f under (4)"),
            ("error_system.eq9_model_sampled", "(9)", rel9,
             "two-link model: ẋ under (8) equals the right-hand side of (9)")):
        worst = float(np.max(rel))
        ok = bool(np.all(np.isfinite(rel)) and worst <= SAMPLED_RTOL)
        checks.append(Check(cid, eq, "identity", "sampled", ok,
                            f"{text}: worst relative residual {format_residual(worst)} over {n} "
                            f"seeded samples (tolerance {SAMPLED_RTOL:.0e})"))
    return checks


