"""The scenario's rule on its gains and Q: AᵀP + PA = −Q must be solvable, and meaningfully.

One rule, stated here for every caller (the scenario parser and ``flnn-sym tune``'s search):
:func:`check_lyapunov` accepts the gains k_p, k_v and ``theorem1.Q`` when P, solved from
AᵀP + PA = −Q (A of (9), :func:`state_matrices`) by the design's solver, leaves a relative
residual of at most :data:`LYAP_RTOL`, evaluated exactly (:func:`lyapunov_gate_residual`,
:func:`lyapunov_residual`), and when κ(k_p, k_v)·λ_max(Q)/λ_min(Q) stays within
:data:`LYAPUNOV_CONDITION_MAX` (:func:`gain_condition`), so that the rounding residual cannot
swamp λ_min(Q). :mod:`flnn_sym.design.lyapunov_design` solves for P with these pieces.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from .limits import ScenarioError
from .schema import Gains, Matrix

__all__ = [
    "LYAP_RTOL",
    "GAIN_CONDITION_MAX",
    "LYAPUNOV_CONDITION_MAX",
    "state_matrix",
    "state_matrices",
    "lyapunov_residual",
    "gain_condition",
    "lyapunov_gate_residual",
    "check_lyapunov",
]

LYAP_RTOL = 1e-12
"""Largest accepted relative residual ‖AᵀP + PA + Q‖ / ‖Q‖ of a computed P."""


def state_matrices(gains: Gains) -> tuple[np.ndarray, np.ndarray]:
    """A and B of the state-space error system (9).

    Parameters
    ----------
    gains : Gains
        k_p and k_v.

    Returns
    -------
    A : (4, 4) ndarray
        [[0, I], [−k_p I, −k_v I]].
    B : (4, 2) ndarray
        [0; I].

    Notes
    -----
    Eq. (9); x = [e; ė]. The symbolic twin is
    :func:`flnn_sym.design.error_system.symbolic_state_matrices`.
    """
    A = state_matrix(gains.kp, gains.kv)
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    return A, B


def state_matrix(kp: float, kv: float, n: int = 2) -> np.ndarray:
    """A of the state-space error system (9) for n joints: the one home of A(k_p, k_v).

    Parameters
    ----------
    kp, kv : float
        The gains.
    n : int
        The number of joints.

    Returns
    -------
    (2n, 2n) ndarray
        [[0, I], [−k_p I, −k_v I]].

    Notes
    -----
    Every numeric A of the package (the scenario's rule, the Lyapunov design, the
    certificates, their re-check, the tuner) is this one; the symbolic twin is
    :func:`flnn_sym.design.error_system.symbolic_state_matrices`.
    """
    eye, zero = np.eye(n), np.zeros((n, n))
    return np.block([[zero, eye], [-kp * eye, -kv * eye]])


def lyapunov_residual(A: np.ndarray, P: np.ndarray, Q: np.ndarray) -> float:
    """The relative residual ‖AᵀP + PA + Q‖_F / ‖Q‖_F of a computed P, exactly, rounded up.

    Parameters
    ----------
    A, P, Q : (n, n) ndarray
        The matrices as stored (each float is the binary rational it is).

    Returns
    -------
    float
        The smallest float r with r² at least the exact ratio of the squared norms; inf when
        Q is zero or the ratio exceeds the floats.

    Notes
    -----
    Evaluated in rational arithmetic, so the value is the residual of the P that is used,
    not of its floating-point evaluation: for k_p = 4, k_v = 1e-8 (Q = 10 I) the
    floating-point ‖AᵀP + PA + Q‖ / ‖Q‖ is 2.5e-16, the exact one 1.25e-9 (the products
    of P's entries, of order 1e9, lose their low digits in double precision). Only the
    standard library is used (no SymPy), so the scenario parser can call it cheaply.
    """
    n = A.shape[0]
    a, p, q = ([[Fraction(float(v)) for v in row] for row in np.asarray(M, dtype=float)]
               for M in (A, P, Q))
    top = bottom = Fraction(0)
    for i in range(n):
        for j in range(n):
            entry = q[i][j] + sum(a[k][i] * p[k][j] + p[i][k] * a[k][j] for k in range(n))
            top += entry * entry
            bottom += q[i][j] * q[i][j]
    if bottom == 0:
        return math.inf
    ratio = top / bottom
    try:
        r = math.sqrt(float(ratio))
    except OverflowError:
        return math.inf
    while Fraction(r) ** 2 < ratio:
        r = math.nextafter(r, math.inf)
    return r


GAIN_CONDITION_MAX = 1e3
"""A condition number κ(k_p, k_v) = ‖A‖₂‖P_I‖₂ of the Lyapunov equation (P_I solves
AᵀP + PA = −I) up to which a backward-stable solver is sure to leave a relative residual of
about c·eps·κ <= 4.4e-13 for any Q (c < 2 measured over k_p, k_v ∈ [1e-8, 1e8]), inside the
tolerance 1e-12 of :func:`flnn_sym.design.lyapunov_design.solve_lyapunov`. A sufficient
condition, not a rule of the scenario nor of ``flnn-sym tune``'s gain search, which judge the
gains by the residual P attains (:func:`check_lyapunov`: k_p = 400, k_v = 40 has κ = 2035 and
residual 4.3e-14)."""

LYAPUNOV_CONDITION_MAX = 1e10
"""Largest κ(k_p, k_v)·λ_max(Q)/λ_min(Q) (:func:`gain_condition` times the condition number
of Q). The float solve of AᵀP + PA = −Q leaves a residual ‖AᵀP + PA + Q‖₂ of about
1.5·eps·κ·λ_max(Q) (measured: at most 1.52·eps·κ·λ_max(Q) over 61 gain pairs with κ <= 1e3
and Q of condition 1e4 to 1e12, diagonal per joint, per coordinate and rotated). At the
limit that is below 3.4e-6·λ_min(Q), so −(AᵀP + PA) keeps Q's smallest eigenvalue, on which
every bound rests, to five digits; at 1e12 the residual reached 0.17·λ_min(Q), and
Q = diag(1e12, 1e-12, 1e12, 1e-12) gave a P that is not positive definite."""


def gain_condition(kp: float, kv: float) -> float:
    """Condition number κ = ‖A‖₂‖P_I‖₂ of the Lyapunov equation of the gains.

    Parameters
    ----------
    kp, kv : float
        Positive gains of (4).

    Returns
    -------
    float
        κ; inf when a product overflows.

    Notes
    -----
    A = [[0, I], [−k_p I, −k_v I]] is A₂ ⊗ I with A₂ = [[0, 1], [−k_p, −k_v]], so the
    solution of AᵀP + PA = −I is P₂ ⊗ I with the closed form p₁₂ = 1/(2k_p),
    p₂₂ = (k_p + 1)/(2k_p k_v), p₁₁ = (k_v² + k_p² + k_p)/(2k_p k_v) (this is
    :func:`flnn_sym.design.error_system.lyapunov_closed_form` at q = 1); the 2-norms of A and P are
    those of A₂ and P₂. :func:`check_lyapunov` bounds its product with the condition of Q
    by :data:`LYAPUNOV_CONDITION_MAX`.
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        p12 = 1.0 / (2.0 * kp)
        p22 = (kp + 1.0) / (2.0 * kp * kv)
        p11 = (kv * kv + kp * kp + kp) / (2.0 * kp * kv)
        P2 = np.array([[p11, p12], [p12, p22]])
        A2 = np.array([[0.0, 1.0], [-kp, -kv]])
        if not (np.all(np.isfinite(P2)) and np.all(np.isfinite(A2))):
            return math.inf
        value = float(np.linalg.norm(A2, 2) * np.linalg.norm(P2, 2))
    return value if math.isfinite(value) else math.inf


def lyapunov_gate_residual(gains: Gains, Q: Matrix) -> float:
    """The relative residual of P solved from AᵀP + PA = −Q for the gains, exactly evaluated.

    Parameters
    ----------
    gains : Gains
        k_p, k_v > 0 (A of (9) is then Hurwitz).
    Q : tuple of tuple of float
        2n × 2n symmetric positive definite (``theorem1.Q``; 4 × 4 for two joints).

    Returns
    -------
    float
        ‖AᵀP + PA + Q‖_F / ‖Q‖_F of the computed P, in rational arithmetic and rounded up
        (:func:`lyapunov_residual`); inf when P is not finite.

    Notes
    -----
    P comes from SciPy's Bartels–Stewart solver (``solve_continuous_lyapunov``), which is
    what python-control's ``lyap`` runs where Slycot is not installed, so this is the
    residual of the P the design uses (:func:`flnn_sym.design.lyapunov_design.solve_lyapunov`;
    where Slycot is installed, the design checks its own P the same way). The solver
    matters: for k_p = 1e-12, k_v = 16 (Q = 10 I) Bartels–Stewart leaves 2.5e-2 where LU on
    the Kronecker form leaves 1e-13, so no other solver may stand in for the design's. SciPy,
    not python-control: reading a scenario must not pay seconds for importing the latter.
    """
    # imported when first used: SciPy takes 0.5 s, and `import flnn_sym.scenario` stays light
    import scipy.linalg

    Q_array = np.array(Q, dtype=float)
    A = state_matrix(gains.kp, gains.kv, Q_array.shape[0] // 2)
    try:
        with np.errstate(all="ignore"):
            P = np.asarray(scipy.linalg.solve_continuous_lyapunov(A.T, -Q_array), dtype=float)
    except (ValueError, np.linalg.LinAlgError):
        return math.inf
    P = 0.5 * (P + P.T)
    if not np.all(np.isfinite(P)):
        return math.inf
    return lyapunov_residual(A, P, Q_array)


def check_lyapunov(gains: Gains, Q: Matrix | np.ndarray) -> None:
    """The scenario's rule on the gains and Q: the Lyapunov equation solvable, and meaningfully.

    Parameters
    ----------
    gains : Gains
        k_p, k_v > 0 (A of (9) is then Hurwitz).
    Q : tuple of tuple of float or (4, 4) ndarray
        Symmetric positive definite (``theorem1.Q``).

    Returns
    -------
    None
        The gains and Q obey the rule.

    Raises
    ------
    ScenarioError
        Field ``gains`` when P solved from AᵀP + PA = −Q leaves a relative residual above
        :data:`LYAP_RTOL` (:func:`lyapunov_gate_residual`, evaluated exactly); field
        ``theorem1.Q`` when κ(k_p, k_v)·λ_max(Q)/λ_min(Q) exceeds
        :data:`LYAPUNOV_CONDITION_MAX`, so that the rounding residual of the solve would swamp
        λ_min(Q).

    Notes
    -----
    The gains are judged by the residual their P attains, not by :data:`GAIN_CONDITION_MAX`
    (k_p = 400, k_v = 40 has κ = 2035 and residual 4.3e-14 at Q = 10 I). The scenario parser
    applies it last (it solves P and imports SciPy); ``flnn-sym tune`` applies it to every
    design it evaluates, so that a tuned design always loads as a scenario.
    """
    residual = lyapunov_gate_residual(gains, Q)
    if not residual <= LYAP_RTOL:
        raise ScenarioError("gains", f"must let AᵀP + PA = −Q (Q of theorem1) be solved to a "
                                     f"relative residual ||AᵀP + PA + Q|| / ||Q|| <= "
                                     f"{LYAP_RTOL:.0e} (got {residual:.3g} for kp = "
                                     f"{gains.kp:g}, kv = {gains.kv:g}, evaluated exactly)")
    eig = np.linalg.eigvalsh(np.array(Q, dtype=float))
    kappa = gain_condition(gains.kp, gains.kv)
    product = kappa * float(eig[-1] / eig[0])
    if not product <= LYAPUNOV_CONDITION_MAX:
        raise ScenarioError("theorem1.Q", f"must keep the Lyapunov solve meaningful: "
                                          f"||A|| ||P_I|| * lambda_max(Q)/lambda_min(Q) <= "
                                          f"{LYAPUNOV_CONDITION_MAX:g} (got {kappa:.3g} * "
                                          f"{eig[-1] / eig[0]:.3g} = {product:.3g}); else "
                                          f"the rounding residual of AᵀP + PA = −Q swamps "
                                          f"lambda_min(Q) = {eig[0]:.3g}")
