"""The Lyapunov analysis of Theorems 1 and 2, eqs. (13)–(31), every step machine-checked.

Theorem 1: V = ½xᵀPx + ½tr(W̃ᵀF⁻¹W̃) (13) is differentiated along the closed loop (9) with
the weight law (12), and the result is proved equal to (15). Each step from (15) to (19) is
a lemma: an identity proved exactly, or an inequality proved by a certificate — the slack
(times a non-negative multiplier) equals an expression that is non-negative by
construction (a sum of squares, a product of non-negative factors). The free weight γ > 0 of
Young's inequality generalises the paper's step (γ = 1).

Theorem 2: the paper stops at "proceed as in Theorem 1". The proof is completed here for
V₂ = V + ½Δ̃ᵀΓ⁻¹Δ̃ (28) with (25), (26), (27), under the assumptions stated in the document:
(23) on the region, Γ diagonal positive and Δ̂(0) ≥ 0 (which keep Δ̂ ≥ 0, hence Δ̂ᵀΨ ≥ 0).

Identities are dimension-generic; they are proved with the paper's dimensions (x ∈ R⁴,
N = 9, two outputs) and a diagonal F (the paper's F = 20·I), and again with N = 2 and a
general symmetric F.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ..design.error_system import symbolic_state_matrices
from ..proof import exact
from ..scenario import Scenario
from .checks import Check, Inequality, check_identity, check_inequality

__all__ = [
    "LyapunovSymbols",
    "lyapunov_symbols",
    "state_matrices_symbolic",
    "weight_law",
    "delta_law",
    "closed_loop_rhs",
    "lyapunov_function",
    "vdot_by_differentiation",
    "eq15_rhs",
    "theorem1_constants",
    "theorem2_constants",
    "theorem1_lemmas",
    "theorem2_lemmas",
    "check_theorem1",
    "check_theorem2",
    "check_assumptions",
]


# --------------------------------------------------------------------------- symbols
def _vec(name: str, n: int) -> sp.Matrix:
    return sp.Matrix([sp.Symbol(f"{name}_{i + 1}", real=True) for i in range(n)])


def _mat(name: str, rows: int, cols: int) -> sp.Matrix:
    return sp.Matrix(rows, cols, lambda i, j: sp.Symbol(f"{name}_{i + 1}{j + 1}", real=True))


def _sym(name: str, n: int) -> sp.Matrix:
    return sp.Matrix(n, n, lambda i, j: sp.Symbol(f"{name}_{min(i, j) + 1}{max(i, j) + 1}",
                                                  real=True))


@dataclass(frozen=True)
class LyapunovSymbols:
    """Symbols of the Lyapunov derivation.

    Parameters
    ----------
    x : (4, 1) sympy.Matrix
        x = [e; ė].
    P : (4, 4) sympy.Matrix
        Symmetric.
    kp, kv : sympy.Symbol
        Gains (positive).
    W, W_hat : (N, 2) sympy.Matrix
        Ideal and estimated weights.
    phi : (N, 1) sympy.Matrix
        Activations.
    eps : (2, 1) sympy.Matrix
        Reconstruction error ε of (7).
    M_inv : (2, 2) sympy.Matrix
        M⁻¹, generic symmetric.
    u_c : (2, 1) sympy.Matrix
        Robustifying term, generic.
    F : (N, N) sympy.Matrix
        Adaptation gain: diagonal or general symmetric.
    F_inv : (N, N) sympy.Matrix
        Its inverse.
    Delta, Delta_hat : (5, 1) sympy.Matrix
        Δ and its estimate (Theorem 2).
    Gamma : (5, 5) sympy.Matrix
        Diagonal, positive (Theorem 2).
    Psi : (5, 1) sympy.Matrix
        Ψ, generic.
    kappa, kappa1, kappa2, nu, c0, m : sympy.Symbol
        Positive constants.

    Notes
    -----
    Built by :func:`lyapunov_symbols`.
    """

    x: sp.Matrix
    P: sp.Matrix
    kp: sp.Symbol
    kv: sp.Symbol
    W: sp.Matrix
    W_hat: sp.Matrix
    phi: sp.Matrix
    eps: sp.Matrix
    M_inv: sp.Matrix
    u_c: sp.Matrix
    F: sp.Matrix
    F_inv: sp.Matrix
    Delta: sp.Matrix
    Delta_hat: sp.Matrix
    Gamma: sp.Matrix
    Psi: sp.Matrix
    kappa: sp.Symbol
    kappa1: sp.Symbol
    kappa2: sp.Symbol
    nu: sp.Symbol
    c0: sp.Symbol
    m: sp.Symbol


def lyapunov_symbols(neurons: int = 9, *, general_F: bool = False) -> LyapunovSymbols:
    """Create the symbols of the Lyapunov derivation.

    Parameters
    ----------
    neurons : int
        N.
    general_F : bool
        A general symmetric F (its inverse by SymPy; keep N small) instead of a diagonal one.

    Returns
    -------
    LyapunovSymbols
        Real symbols; gains and constants positive.

    Notes
    -----
    Γ is diagonal: Theorem 2's completion needs it (document, assumption A2).
    """
    if general_F:
        F = _sym("F", neurons)
        F_inv = F.inv()
    else:
        diag = [sp.Symbol(f"f_{i + 1}", positive=True) for i in range(neurons)]
        F = sp.diag(*diag)
        F_inv = sp.diag(*[1 / d for d in diag])
    gammas = [sp.Symbol(f"gamma_{i + 1}", positive=True) for i in range(5)]
    pos = {name: sp.Symbol(name, positive=True)
           for name in ("k_p", "k_v", "kappa", "kappa_1", "kappa_2", "nu", "c_0", "m")}
    return LyapunovSymbols(
        x=_vec("x", 4), P=_sym("P", 4), kp=pos["k_p"], kv=pos["k_v"],
        W=_mat("W", neurons, 2), W_hat=_mat("What", neurons, 2), phi=_vec("phi", neurons),
        eps=_vec("epsilon", 2), M_inv=_sym("S", 2), u_c=_vec("uc", 2), F=F, F_inv=F_inv,
        Delta=_vec("Delta", 5), Delta_hat=_vec("Deltahat", 5), Gamma=sp.diag(*gammas),
        Psi=_vec("Psi", 5), kappa=pos["kappa"], kappa1=pos["kappa_1"], kappa2=pos["kappa_2"],
        nu=pos["nu"], c0=pos["c_0"], m=pos["m"])


def state_matrices_symbolic(s: LyapunovSymbols) -> tuple[sp.Matrix, sp.Matrix]:
    """A and B of (9) in k_p, k_v.

    Parameters
    ----------
    s : LyapunovSymbols
        The symbols.

    Returns
    -------
    A : (4, 4) sympy.Matrix
        [[0, I], [−k_p I, −k_v I]].
    B : (4, 2) sympy.Matrix
        [0; I].

    Notes
    -----
    :func:`flnn_sym.design.error_system.symbolic_state_matrices` in this derivation's gain symbols;
    the numeric A, B are checked against them in the error-system stage.
    """
    return symbolic_state_matrices(s.kp, s.kv)


def weight_law(s: LyapunovSymbols, B: sp.Matrix, *, kappa: sp.Expr | None = None,
               sign: int = 1) -> sp.Matrix:
    """Ŵ̇ = F φ xᵀ P B − κ F Ŵ, eq. (12) (and (26) with κ₁).

    Parameters
    ----------
    s : LyapunovSymbols
        The symbols.
    B : (4, 2) sympy.Matrix
        Input matrix.
    kappa : sympy expression or None
        The leakage gain; default κ.
    sign : int
        +1 the paper's law; −1 flips the learning term (a deliberately wrong law).

    Returns
    -------
    (N, 2) sympy.Matrix
        Ŵ̇.

    Notes
    -----
    ``sign`` exists so that the tests can show the checks catch a flipped law.
    """
    kappa = s.kappa if kappa is None else kappa
    return sign * s.F * s.phi * s.x.T * s.P * B - kappa * s.F * s.W_hat


def delta_law(s: LyapunovSymbols, B: sp.Matrix, norm_BtPx: sp.Expr) -> sp.Matrix:
    """Δ̂̇ = Γ ‖xᵀPB‖ Ψ − κ₂ Γ Δ̂, eq. (27).

    Parameters
    ----------
    s : LyapunovSymbols
        The symbols.
    B : (4, 2) sympy.Matrix
        Input matrix.
    norm_BtPx : sympy expression
        ‖BᵀPx‖ (a placeholder symbol is fine: the law is linear in it).

    Returns
    -------
    (5, 1) sympy.Matrix
        Δ̂̇.

    Notes
    -----
    B is unused but kept so that the two laws have one signature.
    """
    del B
    return s.Gamma * s.Psi * norm_BtPx - s.kappa2 * s.Gamma * s.Delta_hat


def closed_loop_rhs(s: LyapunovSymbols, A: sp.Matrix, B: sp.Matrix) -> sp.Matrix:
    """ẋ of the state-space form (9).

    Parameters
    ----------
    s : LyapunovSymbols
        The symbols.
    A, B : sympy.Matrix
        State and input matrices.

    Returns
    -------
    (4, 1) sympy.Matrix
        Ax + B(W̃ᵀφ + ε) + B(I − M⁻¹)Ŵᵀφ + BM⁻¹u_c.

    Notes
    -----
    (9) itself is proved from the plant and the law (8) in ``derivations/error_system.md``.
    """
    W_tilde = s.W - s.W_hat
    g = s.W_hat.T * s.phi
    return A * s.x + B * (W_tilde.T * s.phi + s.eps) + B * (sp.eye(2) - s.M_inv) * g \
        + B * s.M_inv * s.u_c


def lyapunov_function(s: LyapunovSymbols, *, theorem: int = 1) -> sp.Expr:
    """V of (13), or V₂ of (28).

    Parameters
    ----------
    s : LyapunovSymbols
        The symbols.
    theorem : int
        1 for (13), 2 for (28).

    Returns
    -------
    sympy.Expr
        ½xᵀPx + ½tr(W̃ᵀF⁻¹W̃) (+ ½Δ̃ᵀΓ⁻¹Δ̃).

    Notes
    -----
    W and Δ are constant, so W̃̇ = −Ŵ̇ and Δ̃̇ = −Δ̂̇.
    """
    W_tilde = s.W - s.W_hat
    V = sp.Rational(1, 2) * (s.x.T * s.P * s.x)[0] \
        + sp.Rational(1, 2) * (W_tilde.T * s.F_inv * W_tilde).trace()
    if theorem == 2:
        D_tilde = s.Delta - s.Delta_hat
        V += sp.Rational(1, 2) * (D_tilde.T * s.Gamma.inv() * D_tilde)[0]
    return V


def vdot_by_differentiation(s: LyapunovSymbols, V: sp.Expr, x_dot: sp.Matrix,
                            W_hat_dot: sp.Matrix,
                            Delta_hat_dot: sp.Matrix | None = None) -> sp.Expr:
    """V̇ along the closed loop by the chain rule: Σ ∂V/∂x ẋ + Σ ∂V/∂Ŵ Ŵ̇ (+ Σ ∂V/∂Δ̂ Δ̂̇).

    Parameters
    ----------
    s : LyapunovSymbols
        The symbols.
    V : sympy.Expr
        The Lyapunov function.
    x_dot : (4, 1) sympy.Matrix
        ẋ.
    W_hat_dot : (N, 2) sympy.Matrix
        Ŵ̇.
    Delta_hat_dot : (5, 1) sympy.Matrix or None
        Δ̂̇ (Theorem 2).

    Returns
    -------
    sympy.Expr
        V̇, expanded.

    Notes
    -----
    Differentiation by SymPy, entry by entry; W and Δ are constants.
    """
    total = sum((sp.diff(V, s.x[i]) * x_dot[i] for i in range(4)), sp.S.Zero)
    rows, cols = s.W_hat.shape
    total += sum((sp.diff(V, s.W_hat[i, j]) * W_hat_dot[i, j]
                  for i in range(rows) for j in range(cols)), sp.S.Zero)
    if Delta_hat_dot is not None:
        total += sum((sp.diff(V, s.Delta_hat[i]) * Delta_hat_dot[i] for i in range(5)),
                     sp.S.Zero)
    return sp.expand(total)


def eq15_rhs(s: LyapunovSymbols, A: sp.Matrix, B: sp.Matrix, W_hat_dot: sp.Matrix, *,
             drop: str = "") -> sp.Expr:
    """The right-hand side of (15), with Q := −(AᵀP + PA).

    Parameters
    ----------
    s : LyapunovSymbols
        The symbols.
    A, B : sympy.Matrix
        State and input matrices.
    W_hat_dot : (N, 2) sympy.Matrix
        Ŵ̇ (W̃̇ = −Ŵ̇).
    drop : str
        Name of a term to leave out (``"eps"``, ``"robust"``, ``"trace"``): a deliberately
        wrong (15) for the tests.

    Returns
    -------
    sympy.Expr
        −½xᵀQx + xᵀPB(W̃ᵀφ + ε) + xᵀPB(I − M⁻¹)Ŵᵀφ + xᵀPBM⁻¹u_c + tr(W̃ᵀF⁻¹W̃̇).

    Notes
    -----
    The OCR prints the last term as tr(ŴF⁻¹Ŵᵀ); it is tr(W̃ᵀF⁻¹W̃̇) (docs/paper.md, errata).
    """
    Q = -(A.T * s.P + s.P * A)
    W_tilde = s.W - s.W_hat
    xPB = s.x.T * s.P * B
    g = s.W_hat.T * s.phi
    terms = {
        "quadratic": -sp.Rational(1, 2) * (s.x.T * Q * s.x)[0],
        "eps": (xPB * (W_tilde.T * s.phi + s.eps))[0],
        "robust": (xPB * (sp.eye(2) - s.M_inv) * g)[0] + (xPB * s.M_inv * s.u_c)[0],
        "trace": (W_tilde.T * s.F_inv * (-W_hat_dot)).trace(),
    }
    return sp.expand(sum((v for k, v in terms.items() if k != drop), sp.S.Zero))


# --------------------------------------------------------------------------- constants
_C = {name: sp.Symbol(name, positive=True) for name in (
    "lambda_minQ", "lambda_maxP", "lambda_minP", "lambda_maxFinv", "lambda_minFinv",
    "lambda_maxGammainv", "lambda_minGammainv", "PB", "epsilon_N", "gamma", "kappa",
    "kappa_1", "kappa_2", "nu", "c_0", "lambda", "V_0", "t")}
_C.update({name: sp.Symbol(name, nonnegative=True) for name in ("W_norm", "Delta_norm")})


def theorem1_constants() -> dict[str, sp.Expr]:
    """λ(γ), δ(γ) of (18) and the ultimate bounds of Theorem 1, as SymPy expressions.

    Returns
    -------
    dict
        ``lam``, ``delta``, ``x_bound``, ``W_tilde_bound``, ``V_bound`` (the right-hand
        side of (20)) and ``symbols`` (name → Symbol).

    Notes
    -----
    λ(γ) = min{(λ_min(Q) − γ)/λ_max(P), κ/λ_max(F⁻¹)},
    δ(γ) = ½κ‖W‖² + ‖PB‖²ε_N²/(2γ) + νc₀; γ = 1 is the paper's (18). The bounds are
    limsup ‖x‖ ≤ √(2δ/(λλ_min(P))) and limsup ‖W̃‖ ≤ √(2δ/(λλ_min(F⁻¹))). They hold only
    when λ(γ) > 0, i.e. λ_min(Q) > γ.
    """
    c = _C
    lam = sp.Min((c["lambda_minQ"] - c["gamma"]) / c["lambda_maxP"],
                 c["kappa"] / c["lambda_maxFinv"])
    delta = c["kappa"] * c["W_norm"] ** 2 / 2 + c["PB"] ** 2 * c["epsilon_N"] ** 2 / (
        2 * c["gamma"]) + c["nu"] * c["c_0"]
    return {"lam": lam, "delta": delta,
            "x_bound": sp.sqrt(2 * delta / (lam * c["lambda_minP"])),
            "W_tilde_bound": sp.sqrt(2 * delta / (lam * c["lambda_minFinv"])),
            "V_bound": delta / lam + (c["V_0"] - delta / lam) * sp.exp(-lam * c["t"]),
            "symbols": dict(c)}


def theorem2_constants() -> dict[str, sp.Expr]:
    """λ₂, δ₂ and the ultimate bounds of the completed Theorem 2, as SymPy expressions.

    Returns
    -------
    dict
        ``lam``, ``delta``, ``x_bound``, ``W_tilde_bound``, ``Delta_tilde_bound``,
        ``V_bound`` and ``symbols``.

    Notes
    -----
    λ₂ = min{λ_min(Q)/λ_max(P), κ₁/λ_max(F⁻¹), κ₂/λ_max(Γ⁻¹)},
    δ₂ = ½κ₁‖W‖² + ½κ₂‖Δ‖² + ν (no Young step on ε, so no "− 1" and no ε_N).
    """
    c = _C
    lam = sp.Min(c["lambda_minQ"] / c["lambda_maxP"], c["kappa_1"] / c["lambda_maxFinv"],
                 c["kappa_2"] / c["lambda_maxGammainv"])
    delta = c["kappa_1"] * c["W_norm"] ** 2 / 2 + c["kappa_2"] * c["Delta_norm"] ** 2 / 2 \
        + c["nu"]
    return {"lam": lam, "delta": delta,
            "x_bound": sp.sqrt(2 * delta / (lam * c["lambda_minP"])),
            "W_tilde_bound": sp.sqrt(2 * delta / (lam * c["lambda_minFinv"])),
            "Delta_tilde_bound": sp.sqrt(2 * delta / (lam * c["lambda_minGammainv"])),
            "V_bound": delta / lam + (c["V_0"] - delta / lam) * sp.exp(-lam * c["t"]),
            "symbols": dict(c)}


# --------------------------------------------------------------------------- lemmas
def _nn(name: str) -> sp.Symbol:
    return sp.Symbol(name, nonnegative=True)


def _real(names: str) -> tuple[sp.Symbol, ...]:
    return sp.symbols(names, real=True)


def _frobenius_lemma(rows: int, cols: int, eq: str) -> Inequality:
    R = _mat("r", rows, cols)
    v = _vec("v", cols)
    lhs = sum((R * v)[i] ** 2 for i in range(rows))
    rhs = sum(R[i, j] ** 2 for i in range(rows) for j in range(cols)) * \
        sum(v[j] ** 2 for j in range(cols))
    cert = sum((R[i, j] * v[k] - R[i, k] * v[j]) ** 2 for i in range(rows)
               for j in range(cols) for k in range(j + 1, cols))
    return Inequality(id=f"lyapunov.frobenius_{rows}x{cols}", equation=eq, lhs=lhs, rhs=rhs,
                      certificate=cert,
                      statement=f"‖Rv‖² ≤ ‖R‖_F²‖v‖² for R ∈ R^{rows}×{cols} (Lagrange's "
                                f"identity): so ‖Rv‖ ≤ ‖R‖_F‖v‖")


def theorem1_lemmas(*, robust_slack_sign: int = 1, drop_minus_one: bool = False) -> list:
    """The scalar steps from (15) to (20) as certificates.

    Parameters
    ----------
    robust_slack_sign : int
        +1 the true certificate of the robust-term step; −1 a deliberately wrong one.
    drop_minus_one : bool
        Claim λ = min{λ_min(Q)/λ_max(P), …} (the "− γ" dropped): a wrong step.

    Returns
    -------
    list of Inequality or Check
        Each step of the chain in order.

    Notes
    -----
    Placeholders (non-negative symbols) stand for the facts each step uses; the detail of
    each check lists them.
    """
    out = []
    # xᵀPB M⁻¹ BᵀPx ≥ m‖BᵀPx‖²  (2×2 SOS)
    y1, y2, s11, s12, s22 = _real("y_1 y_2 s_11 s_12 s_22")
    m = sp.Symbol("m", positive=True)
    a, dm = _nn("a_11"), _nn("d_m")
    out.append(Inequality(
        id="lyapunov.minv_quadratic", equation="(10)–(11), (16)",
        lhs=m * (y1**2 + y2**2), rhs=s11 * y1**2 + 2 * s12 * y1 * y2 + s22 * y2**2,
        certificate=(a * y1 + s12 * y2) ** 2 + dm * y2**2, multiplier=a,
        hypotheses=((a, s11 - m, "s₁₁ − m ≥ 0"),
                    (dm, (s11 - m) * (s22 - m) - s12**2, "det(M⁻¹ − mI) ≥ 0: M⁻¹ − mI ⪰ 0 "
                                                        "because m ≤ λ_min(M⁻¹), eq. (11)")),
        degenerate="s₁₁ = m with M⁻¹ − mI ⪰ 0 forces s₁₂ = 0, and the slack is "
                   "(s₂₂ − m)y₂² ≥ 0",
        statement="yᵀM⁻¹y ≥ m‖y‖² with y = BᵀPx"))
    # Cauchy–Schwarz and the Frobenius bound (squared)
    z1, z2 = _real("z_1 z_2")
    out.append(Inequality(
        id="lyapunov.cauchy_schwarz", equation="(16)", lhs=(y1 * z1 + y2 * z2) ** 2,
        rhs=(y1**2 + y2**2) * (z1**2 + z2**2), certificate=(y1 * z2 - y2 * z1) ** 2,
        statement="(yᵀz)² ≤ ‖y‖²‖z‖² in R²: so xᵀPBε ≤ ‖BᵀPx‖‖ε‖"))
    out.append(_frobenius_lemma(2, 2, "(11), (16)"))
    out.append(_frobenius_lemma(2, 4, "(16)"))
    # robust term: c0 a − c0 a²/(a+ν) ≤ c0 ν
    A_, nu, c0 = _nn("a"), sp.Symbol("nu", positive=True), sp.Symbol("c_0", positive=True)
    out.append(Inequality(
        id="lyapunov.robust_term", equation="(10), (16)",
        lhs=c0 * A_ - c0 * A_**2 / (A_ + nu), rhs=c0 * nu,
        certificate=robust_slack_sign * c0 * nu**2 / (A_ + nu),
        statement="with a = ‖BᵀPx‖‖Ŵᵀφ‖ ≥ 0: c₀a − c₀a²/(a + ν) ≤ c₀ν"))
    # robust term through M⁻¹:  xᵀPBM⁻¹u_c ≤ −c0 a²/(a+ν)
    K, q = _nn("K"), _nn("q_m")
    Y2 = _nn("Y2")
    out.append(Inequality(
        id="lyapunov.robust_term_Minv", equation="(10)", lhs=-K * (m * Y2 + q),
        rhs=-K * m * Y2, certificate=K * q,
        hypotheses=((q, q, "yᵀM⁻¹y − m‖y‖² ≥ 0 (lyapunov.minv_quadratic)"),),
        statement="xᵀPBM⁻¹u_c = −K·yᵀM⁻¹y ≤ −K m‖y‖² = −c₀a²/(a + ν), "
                  "K = c₀‖Ŵᵀφ‖²/(m(a + ν)) ≥ 0"))
    # Young with weight γ
    X, p, e, g = _nn("X"), _nn("p"), _nn("e_N"), sp.Symbol("gamma", positive=True)
    out.append(Inequality(
        id="lyapunov.young", equation="(16)–(17)", lhs=X * p * e,
        rhs=g / 2 * X**2 + p**2 * e**2 / (2 * g), certificate=(g * X - p * e) ** 2,
        multiplier=2 * g,
        statement="‖x‖‖PB‖ε_N ≤ (γ/2)‖x‖² + ‖PB‖²ε_N²/(2γ) for any γ > 0 (the paper: γ = 1)"))
    # (16) → (17)
    lq, k = sp.Symbol("lambda_minQ", positive=True), sp.Symbol("kappa", positive=True)
    qx, w2, wh2, Wn2, yg = (_nn(n) for n in ("q_x", "w2", "wh2", "Wn2", "y_g"))
    rhs16 = (-(lq * X**2 + qx) / 2 + k * (Wn2 - w2 - wh2) / 2
             + (g / 2 * X**2 + p**2 * e**2 / (2 * g) - yg) + nu * c0)
    delta = k * Wn2 / 2 + p**2 * e**2 / (2 * g) + nu * c0
    rhs17 = -(lq - g) * X**2 / 2 - k * w2 / 2 + delta
    out.append(Inequality(
        id="lyapunov.eq16_to_eq17", equation="(16)–(18)", lhs=rhs16, rhs=rhs17,
        certificate=qx / 2 + k * wh2 / 2 + yg,
        hypotheses=((qx, qx, "xᵀQx − λ_min(Q)‖x‖² ≥ 0 (Rayleigh)"),
                    (yg, yg, "the Young slack ≥ 0 (lyapunov.young)")),
        statement="(16) with tr(W̃ᵀŴ) = ½(‖W‖² − ‖W̃‖² − ‖Ŵ‖²) and Young(γ) gives (17): "
                  "V̇ ≤ −½(λ_min(Q) − γ)‖x‖² − ½κ‖W̃‖² + δ(γ)"))
    # (17) → (19)
    lP, lF, lam, V = (sp.Symbol(n, positive=True) for n in ("lambda_maxP", "lambda_maxFinv",
                                                           "lambda", "V"))
    c1, c2, vg = _nn("c_1"), _nn("c_2"), _nn("v_g")
    lam_x = (lq if drop_minus_one else lq - g)
    out.append(Inequality(
        id="lyapunov.eq17_to_eq19", equation="(14), (17)–(19)", lhs=rhs17,
        rhs=-lam * V + delta,
        certificate=c1 * X**2 / 2 + c2 * w2 / 2 + lam * vg,
        hypotheses=((c1, lam_x - lam * lP, "λ ≤ (λ_min(Q) − γ)/λ_max(P)"),
                    (c2, k - lam * lF, "λ ≤ κ/λ_max(F⁻¹)"),
                    (vg, lP * X**2 / 2 + lF * w2 / 2 - V, "V ≤ ½λ_max(P)‖x‖² + "
                                                          "½λ_max(F⁻¹)‖W̃‖², eq. (14)")),
        statement="(17) gives V̇ ≤ −λV + δ (19) with λ = min{(λ_min(Q) − γ)/λ_max(P), "
                  "κ/λ_max(F⁻¹)}"))
    return out


def theorem2_lemmas(*, drop_delta_law: bool = False) -> list:
    """The scalar steps of the completed Theorem 2, (29)–(31) and on to (19)-(20).

    Parameters
    ----------
    drop_delta_law : bool
        Leave out the κ₂ leakage of (27) in the final step: a deliberately wrong claim.

    Returns
    -------
    list of Inequality
        Triangle inequality, (30), the robust term, the chain to V̇₂ ≤ −λ₂V₂ + δ₂.

    Notes
    -----
    Placeholders stand for the facts each step uses; the detail lists them.
    """
    out = []
    a1, a2, b1, b2 = _real("a_1 a_2 b_1 b_2")
    na, nb_ = sp.sqrt(a1**2 + a2**2), sp.sqrt(b1**2 + b2**2)
    cs = _nn("s_cs")
    out.append(Inequality(
        id="lyapunov.thm2_triangle", equation="(30)", lhs=(a1 + b1) ** 2 + (a2 + b2) ** 2,
        rhs=(na + nb_) ** 2, certificate=2 * cs,
        hypotheses=((cs, na * nb_ - a1 * b1 - a2 * b2, "‖a‖‖b‖ − aᵀb ≥ 0 (Cauchy–Schwarz)"),),
        statement="‖a + b‖² ≤ (‖a‖ + ‖b‖)²: the triangle inequality"))
    # (30): ‖ε + (I − M⁻¹)Ŵᵀφ‖ ≤ ΔᵀΨ
    d1, d2, d3, X, Wn, phin, c0, gn, en, rn, sn = (
        _nn(n) for n in ("delta_1", "delta_2", "delta_3", "X", "Wn", "phin", "c0", "gn",
                         "en", "rn", "sn"))
    s24, s11, s_tri = _nn("s_24"), _nn("s_11"), _nn("s_tri")
    eta = d1 + d2 * X + d3 * X**2
    DeltaPsi = d1 * 1 + d2 * X + d3 * X**2 + Wn * phin + c0 * gn
    out.append(Inequality(
        id="lyapunov.thm2_eq30", equation="(23), (24), (30)", lhs=sn, rhs=DeltaPsi,
        certificate=s24 + s11 + s_tri,
        hypotheses=((s24, eta + Wn * phin - en, "‖ε‖ ≤ η + ‖W‖‖φ‖, (23)–(24): ε = f − Wᵀφ, "
                                                "‖f‖ ≤ η, ‖Wᵀφ‖ ≤ ‖W‖_F‖φ‖"),
                    (s11, c0 * gn - rn, "‖(I − M⁻¹)Ŵᵀφ‖ ≤ c₀‖Ŵᵀφ‖ (lyapunov.frobenius_2x2, "
                                        "(11))"),
                    (s_tri, en + rn - sn, "‖ε + (I − M⁻¹)Ŵᵀφ‖ ≤ ‖ε‖ + ‖(I − M⁻¹)Ŵᵀφ‖ "
                                          "(lyapunov.thm2_triangle)")),
        statement="‖ε + (I − M⁻¹)Ŵᵀφ‖ ≤ δ₁ + δ₂‖x‖ + δ₃‖x‖² + ‖W‖‖φ‖ + c₀‖Ŵᵀφ‖ = ΔᵀΨ"))
    A_, nu = _nn("a"), sp.Symbol("nu", positive=True)
    out.append(Inequality(
        id="lyapunov.thm2_robust_term", equation="(25), (31)", lhs=A_ - A_**2 / (A_ + nu),
        rhs=nu, certificate=nu**2 / (A_ + nu),
        statement="with a = ‖BᵀPx‖Δ̂ᵀΨ ≥ 0 (needs Δ̂ᵀΨ ≥ 0, assumption A2): "
                  "a − a²/(a + ν) ≤ ν"))
    # chain: V̇₂ ≤ −½λ_min(Q)‖x‖² − ½κ₁‖W̃‖² − ½κ₂‖Δ̃‖² + δ₂
    lq = sp.Symbol("lambda_minQ", positive=True)
    k1, k2 = sp.Symbol("kappa_1", positive=True), sp.Symbol("kappa_2", positive=True)
    qx, w2, wh2, Wn2, d2_, dh2, Dn2 = (_nn(n) for n in ("q_x", "w2", "wh2", "Wn2", "dt2",
                                                         "dh2", "Dn2"))
    nbx, s_cs2, s30, s_rob, s_m = (_nn(n) for n in ("n_b", "s_cs2", "s_30", "s_rob", "s_m"))
    Dh_Psi_term, Dt_Psi = _nn("DhPsi"), sp.Symbol("DtPsi", real=True)
    # V̇₂ after the two laws: −½xᵀQx + xᵀPB(ε + Rg) + xᵀPBM⁻¹u_c + κ₁tr(W̃ᵀŴ)
    #                        − n_b Δ̃ᵀΨ + κ₂Δ̃ᵀΔ̂
    xPB_sum = nbx * (Dt_Psi + Dh_Psi_term) - s_cs2 - nbx * s30        # ≤ n_b ΔᵀΨ
    a_ = nbx * Dh_Psi_term
    robust = -(a_**2 / (a_ + nu)) - s_m                                   # ≤ −a²/(a+ν)
    leak2 = 0 if drop_delta_law else k2 * (Dn2 - d2_ - dh2) / 2
    vdot2 = (-(lq * X**2 + qx) / 2 + xPB_sum + robust + k1 * (Wn2 - w2 - wh2) / 2
             - nbx * Dt_Psi + leak2)
    delta2 = k1 * Wn2 / 2 + k2 * Dn2 / 2 + nu
    bound2 = -lq * X**2 / 2 - k1 * w2 / 2 - k2 * d2_ / 2 + delta2
    out.append(Inequality(
        id="lyapunov.thm2_chain", equation="(29)–(31)", lhs=vdot2, rhs=bound2,
        certificate=qx / 2 + s_cs2 + nbx * s30 + s_m + k1 * wh2 / 2 + k2 * dh2 / 2
        + nu**2 / (a_ + nu),
        hypotheses=((qx, qx, "xᵀQx − λ_min(Q)‖x‖² ≥ 0"),
                    (s_cs2, s_cs2, "xᵀPB(ε + (I − M⁻¹)Ŵᵀφ) ≤ ‖BᵀPx‖‖ε + (I − M⁻¹)Ŵᵀφ‖"),
                    (s30, s30, "(30), lyapunov.thm2_eq30"),
                    (s_m, s_m, "xᵀPBM⁻¹u_c ≤ −a²/(a + ν), lyapunov.minv_quadratic"),
                    (Dh_Psi_term, Dh_Psi_term, "Δ̂ᵀΨ ≥ 0, assumption A2")),
        statement="with (26), (27), tr(W̃ᵀŴ) = ½(‖W‖² − ‖W̃‖² − ‖Ŵ‖²) and "
                  "Δ̃ᵀΔ̂ = ½(‖Δ‖² − ‖Δ̃‖² − ‖Δ̂‖²): V̇₂ ≤ −½λ_min(Q)‖x‖² − ½κ₁‖W̃‖² − "
                  "½κ₂‖Δ̃‖² + δ₂, δ₂ = ½κ₁‖W‖² + ½κ₂‖Δ‖² + ν"))
    lP, lF, lG, lam, V = (sp.Symbol(n, positive=True) for n in (
        "lambda_maxP", "lambda_maxFinv", "lambda_maxGammainv", "lambda_2", "V_2"))
    c1, c2, c3, vg = _nn("c_1"), _nn("c_2"), _nn("c_3"), _nn("v_g")
    out.append(Inequality(
        id="lyapunov.thm2_eq19", equation="(28), (19)", lhs=bound2, rhs=-lam * V + delta2,
        certificate=c1 * X**2 / 2 + c2 * w2 / 2 + c3 * d2_ / 2 + lam * vg,
        hypotheses=((c1, lq - lam * lP, "λ₂ ≤ λ_min(Q)/λ_max(P)"),
                    (c2, k1 - lam * lF, "λ₂ ≤ κ₁/λ_max(F⁻¹)"),
                    (c3, k2 - lam * lG, "λ₂ ≤ κ₂/λ_max(Γ⁻¹)"),
                    (vg, lP * X**2 / 2 + lF * w2 / 2 + lG * d2_ / 2 - V,
                     "V₂ ≤ ½λ_max(P)‖x‖² + ½λ_max(F⁻¹)‖W̃‖² + ½λ_max(Γ⁻¹)‖Δ̃‖²")),
        statement="V̇₂ ≤ −λ₂V₂ + δ₂ with λ₂ = min{λ_min(Q)/λ_max(P), κ₁/λ_max(F⁻¹), "
                  "κ₂/λ_max(Γ⁻¹)}"))
    # invariance of Δ̂ ≥ 0 for diagonal Γ
    t, gi, k2i = sp.Symbol("t", real=True), sp.Symbol("gamma_i", positive=True), k2
    Dh = sp.Function("Deltahat_i")(t)
    nb_t, psi_t = sp.Function("n_b")(t), sp.Function("Psi_i")(t)
    law = gi * nb_t * psi_t - k2i * gi * Dh
    deriv = sp.diff(sp.exp(gi * k2i * t) * Dh, t).subs(sp.Derivative(Dh, t), law)
    P_nb, P_psi = _nn("N_b"), _nn("Psi_i")
    out.append(Inequality(
        id="lyapunov.thm2_invariance", equation="(27)", lhs=sp.S.Zero,
        rhs=deriv.subs({nb_t: P_nb, psi_t: P_psi}),
        certificate=sp.exp(gi * k2i * t) * gi * P_nb * P_psi,
        statement="for diagonal Γ: d/dt(e^{γᵢκ₂t}Δ̂ᵢ) = e^{γᵢκ₂t}γᵢ‖BᵀPx‖Ψᵢ ≥ 0 (Ψᵢ ≥ 0, "
                  "norms), so Δ̂ᵢ(t) ≥ e^{−γᵢκ₂t}Δ̂ᵢ(0) ≥ 0 and Δ̂ᵀΨ ≥ 0"))
    return out


def check_theorem1(*, weight_sign: int = 1, drop: str = "", robust_slack_sign: int = 1,
                   drop_minus_one: bool = False) -> list[Check]:
    """Every check of Theorem 1, (13)–(20).

    Parameters
    ----------
    weight_sign : int
        +1 the law (12); −1 the learning term flipped (a deliberately wrong law).
    drop : str
        A term to drop from (15) (see :func:`eq15_rhs`), for the tests.
    robust_slack_sign, drop_minus_one : int, bool
        Passed to :func:`theorem1_lemmas`, for the tests.

    Returns
    -------
    list of Check
        (15) by differentiation (N = 9, diagonal F; N = 2, general F), the weight law
        cancelling xᵀPBW̃ᵀφ, the trace identity, each scalar lemma, (20), the bounds.

    Notes
    -----
    All symbolic; none is sampled.
    """
    checks = []
    for neurons, general in ((9, False), (2, True)):
        s = lyapunov_symbols(neurons, general_F=general)
        A, B = state_matrices_symbolic(s)
        W_hat_dot = weight_law(s, B, sign=weight_sign)
        V = lyapunov_function(s)
        Vdot = vdot_by_differentiation(s, V, closed_loop_rhs(s, A, B), W_hat_dot)
        label = "N = 9, F diagonal" if not general else "N = 2, F general symmetric"
        suffix = "" if not general else "_general_F"
        checks.append(check_identity(
            id=f"lyapunov.eq15{suffix}", equation="(13), (15)", lhs=Vdot,
            rhs=eq15_rhs(s, A, B, W_hat_dot, drop=drop),
            statement=f"V̇ of (13) along (9) with (12), by differentiation, equals (15) "
                      f"({label})"))
        W_tilde = s.W - s.W_hat
        xPB = s.x.T * s.P * B
        lhs = (xPB * W_tilde.T * s.phi)[0] + (W_tilde.T * s.F_inv * (-W_hat_dot)).trace()
        checks.append(check_identity(
            id=f"lyapunov.weight_law{suffix}", equation="(12), (15)–(16)", lhs=lhs,
            rhs=s.kappa * (W_tilde.T * s.W_hat).trace(),
            statement=f"the weight law cancels xᵀPBW̃ᵀφ: xᵀPBW̃ᵀφ + tr(W̃ᵀF⁻¹W̃̇) = "
                      f"κ tr(W̃ᵀŴ) ({label})"))
    s = lyapunov_symbols(9)
    W_tilde = s.W - s.W_hat
    checks.append(check_identity(
        id="lyapunov.trace_identity", equation="(16)–(17)", lhs=(W_tilde.T * s.W_hat).trace(),
        rhs=((s.W.T * s.W).trace() - (W_tilde.T * W_tilde).trace()
             - (s.W_hat.T * s.W_hat).trace()) / 2,
        statement="tr(W̃ᵀŴ) = ½(‖W‖² − ‖W̃‖² − ‖Ŵ‖²), W̃ = W − Ŵ (N = 9)"))
    checks += [check_inequality(lemma) for lemma in
               theorem1_lemmas(robust_slack_sign=robust_slack_sign,
                               drop_minus_one=drop_minus_one)]
    consts = theorem1_constants()
    c = consts["symbols"]
    lam, delta = sp.Symbol("lambda", positive=True), sp.Symbol("delta", positive=True)
    y = delta / lam + (c["V_0"] - delta / lam) * sp.exp(-lam * c["t"])
    checks.append(check_identity(
        id="lyapunov.eq20", equation="(19)–(20)",
        lhs=sp.Matrix([sp.diff(y, c["t"]) + lam * y - delta, y.subs(c["t"], 0)]),
        rhs=sp.Matrix([0, c["V_0"]]),
        statement="y(t) = δ/λ + (V(0) − δ/λ)e^{−λt} solves ẏ = −λy + δ, y(0) = V(0); by the "
                  "comparison lemma V(t) ≤ y(t)"))
    lmp, lmf = c["lambda_minP"], c["lambda_minFinv"]
    xb = sp.sqrt(2 * delta / (lam * lmp))
    wb = sp.sqrt(2 * delta / (lam * lmf))
    checks.append(check_identity(
        id="lyapunov.ultimate_bounds", equation="(14), (20)",
        lhs=sp.Matrix([lmp * xb**2 / 2, lmf * wb**2 / 2]), rhs=sp.Matrix([delta / lam] * 2),
        statement="½λ_min(P)‖x‖² ≤ V and ½λ_min(F⁻¹)‖W̃‖² ≤ V with V → δ/λ give limsup ‖x‖ ≤ "
                  "√(2δ/(λλ_min(P))), limsup ‖W̃‖ ≤ √(2δ/(λλ_min(F⁻¹)))"))
    return checks


def check_theorem2(*, drop_delta_law: bool = False, delta_sign: int = 1) -> list[Check]:
    """Every check of the completed Theorem 2, (21)–(31).

    Parameters
    ----------
    drop_delta_law : bool
        Passed to :func:`theorem2_lemmas`, for the tests.
    delta_sign : int
        −1 flips the learning term of (27): a deliberately wrong law.

    Returns
    -------
    list of Check
        V̇₂ by differentiation, the two laws cancelling, the scalar lemmas.

    Notes
    -----
    Γ is diagonal (assumption A2), so Γ⁻¹ is exact.
    """
    s = lyapunov_symbols(9)
    A, B = state_matrices_symbolic(s)
    nb = _nn("n_b")
    W_hat_dot = weight_law(s, B, kappa=s.kappa1)
    D_hat_dot = delta_law(s, B, nb)
    if delta_sign != 1:
        D_hat_dot = s.Gamma * s.Psi * nb * delta_sign - s.kappa2 * s.Gamma * s.Delta_hat
    V2 = lyapunov_function(s, theorem=2)
    Vdot = vdot_by_differentiation(s, V2, closed_loop_rhs(s, A, B), W_hat_dot, D_hat_dot)
    D_tilde = s.Delta - s.Delta_hat
    rhs = eq15_rhs(s, A, B, W_hat_dot) + (D_tilde.T * s.Gamma.inv() * (-D_hat_dot))[0]
    checks = [check_identity(
        id="lyapunov.thm2_vdot", equation="(28)–(29)", lhs=Vdot, rhs=rhs,
        statement="V̇₂ of (28) along (9) with (26), (27), by differentiation, equals (15) with "
                  "κ₁ plus Δ̃ᵀΓ⁻¹Δ̃̇ (N = 9, F and Γ diagonal)")]
    checks.append(check_identity(
        id="lyapunov.thm2_delta_law", equation="(27), (31)",
        lhs=nb * (D_tilde.T * s.Psi)[0] + (D_tilde.T * s.Gamma.inv() * (-D_hat_dot))[0],
        rhs=s.kappa2 * (D_tilde.T * s.Delta_hat)[0],
        statement="the Δ̂ law cancels ‖xᵀPB‖Δ̃ᵀΨ: ‖xᵀPB‖Δ̃ᵀΨ + Δ̃ᵀΓ⁻¹Δ̃̇ = κ₂Δ̃ᵀΔ̂"))
    checks.append(check_identity(
        id="lyapunov.thm2_delta_identity", equation="(31)", lhs=(D_tilde.T * s.Delta_hat)[0],
        rhs=((s.Delta.T * s.Delta)[0] - (D_tilde.T * D_tilde)[0]
             - (s.Delta_hat.T * s.Delta_hat)[0]) / 2,
        statement="Δ̃ᵀΔ̂ = ½(‖Δ‖² − ‖Δ̃‖² − ‖Δ̂‖²)"))
    checks += [check_inequality(lemma) for lemma in
               theorem2_lemmas(drop_delta_law=drop_delta_law)]
    return checks


def check_assumptions(scenario: Scenario) -> list[Check]:
    """The assumptions of the two theorems, on the scenario's numbers, in exact arithmetic.

    Parameters
    ----------
    scenario : Scenario
        Supplies Q, Γ and Δ̂(0).

    Returns
    -------
    list of Check
        ``lyapunov.theorem1_applies`` (λ_min(Q) > 1, the paper's γ = 1),
        ``lyapunov.theorem2_assumptions`` (Γ diagonal positive, Δ̂(0) ≥ 0).

    Notes
    -----
    The binary floats of the scenario are converted to rationals exactly; Q − I ≻ 0 is
    decided by Sylvester's criterion. A scenario with λ_min(Q) ≤ 1 is told that Theorem 1
    as printed gives no bound (its λ would not be positive); the generalised Young step
    still gives one for any γ < λ_min(Q).
    """
    applies = exact.is_positive_definite(exact.shifted(scenario.theorem1.Q, shift=-1))
    lam_min = float(np.linalg.eigvalsh(np.array(scenario.theorem1.Q)).min())
    detail = (f"λ_min(Q) = {lam_min:.10g} > 1 (Q − I ≻ 0 by Sylvester, exact): Theorem 1 "
              f"applies with γ = 1" if applies else
              f"λ_min(Q) = {lam_min:.10g} ≤ 1: Theorem 1 as printed (γ = 1) gives NO bound "
              f"for this scenario (λ = (λ_min(Q) − 1)/λ_max(P) ≤ 0); the generalised Young "
              f"step gives one for any γ < λ_min(Q)")
    checks = [Check("lyapunov.theorem1_applies", "(17)–(18)", "bound", "symbolic", applies,
                    detail)]
    G = exact.rational_matrix(scenario.theorem2.Gamma).to_list()
    diagonal = all(G[i][j] == 0 for i in range(5) for j in range(5) if i != j)
    positive = all(G[i][i] > 0 for i in range(5))
    nonneg = all(v >= 0 for v in scenario.theorem2.Delta0)
    ok = diagonal and positive and nonneg
    checks.append(Check(
        "lyapunov.theorem2_assumptions", "(27)", "bound", "symbolic", ok,
        "Γ is diagonal with positive entries and Δ̂(0) ≥ 0, so Δ̂ stays ≥ 0 "
        "(lyapunov.thm2_invariance)" if ok else
        "Γ must be diagonal with positive entries and Δ̂(0) ≥ 0 for the completed proof of "
        "Theorem 2 (Δ̂ ≥ 0 is not guaranteed otherwise)"))
    return checks


