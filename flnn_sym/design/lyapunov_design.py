"""The numeric Lyapunov design of the error system (9): A, B, and P of AᵀP + PA = −Q.

With x = [e; ė] and the gains k_p, k_v,

    A = [[0, I], [−k_p I, −k_v I]],   B = [0; I],   AᵀP + PA = −Q.

The scenario's rule on the gains and Q builds A and B
(:func:`flnn_sym.scenario.state_matrices`) and the exact residual
(:func:`flnn_sym.scenario.lyapunov_residual`); :func:`solve_lyapunov` solves for P with
python-control's ``lyap`` (imported there, when first needed) and rejects a residual above
:data:`flnn_sym.scenario.LYAP_RTOL`, and :func:`lyapunov_design` bundles what the
controllers, the bounds, the certificate and the verification use (P, its extreme
eigenvalues, ‖PB‖_F, the eigenvalues of A), cached per (gains, Q) with read-only arrays. The
symbolic twin and the checks of P (SciPy, exact rational, closed form) are in
:mod:`flnn_sym.design.error_system`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..caches import cached, freeze_arrays
from ..scenario import (
    LYAP_RTOL,
    Gains,
    Scenario,
    ScenarioError,
    lyapunov_residual,
    state_matrix,
)

__all__ = [
    "LyapunovDesign",
    "solve_lyapunov",
    "lyapunov_design",
]

def solve_lyapunov(A: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Solve AᵀP + PA = −Q for the symmetric P.

    Parameters
    ----------
    A : (n, n) ndarray
        Hurwitz matrix.
    Q : (n, n) ndarray
        Symmetric positive definite.

    Returns
    -------
    P : (n, n) ndarray
        Symmetric positive definite solution.

    Raises
    ------
    ValueError
        When the residual (:func:`flnn_sym.scenario.lyapunov_residual`) exceeds
        :data:`flnn_sym.scenario.LYAP_RTOL` or P is not positive definite.

    Notes
    -----
    python-control's ``lyap(A, Q)`` solves A X + X Aᵀ + Q = 0, so it is called with Aᵀ.
    The result is symmetrised (it is symmetric up to rounding). python-control is imported
    here, when first needed, since importing it takes seconds.
    """
    import control

    P = np.asarray(control.lyap(A.T, Q), dtype=float)
    P = 0.5 * (P + P.T)
    residual = lyapunov_residual(A, P, Q)
    if not residual <= LYAP_RTOL:
        raise ValueError(f"Lyapunov residual {residual:.2e} exceeds {LYAP_RTOL:.0e}")
    if np.linalg.eigvalsh(P).min() <= 0:
        raise ValueError("P is not positive definite (A is not Hurwitz)")
    return P


@dataclass(frozen=True)
class LyapunovDesign:
    """A, B, Q, P of a scenario and the numbers the bounds use.

    Parameters
    ----------
    A : (4, 4) ndarray
        State matrix of (9).
    B : (4, 2) ndarray
        Input matrix of (9).
    Q : (4, 4) ndarray
        From the scenario (``theorem1.Q``).
    P : (4, 4) ndarray
        AᵀP + PA = −Q.
    eig_A : (4,) ndarray
        Eigenvalues of A, sorted by real part (complex).
    lam_min_P, lam_max_P : float
        Extreme eigenvalues of P.
    lam_min_Q : float
        Smallest eigenvalue of Q.
    PB_norm : float
        ‖PB‖_F (the paper's matrix norm is Frobenius).
    residual : float
        ‖AᵀP + PA + Q‖_F / ‖Q‖_F, exact and rounded up
        (:func:`flnn_sym.scenario.lyapunov_residual`).

    Notes
    -----
    Built by :func:`lyapunov_design` (cached per gains and Q, so shared by every caller: its
    arrays are read-only); the Lyapunov equation is that of (10)–(12), and
    :mod:`flnn_sym.derivation.lyapunov` takes λ_min(P), λ_max(P), λ_min(Q) and ‖PB‖_F of (14)–(18)
    from
    here.
    """

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    P: np.ndarray
    eig_A: np.ndarray
    lam_min_P: float
    lam_max_P: float
    lam_min_Q: float
    PB_norm: float
    residual: float

    def __post_init__(self) -> None:
        freeze_arrays(self)


def _design(gains: Gains, Q_rows: tuple[tuple[float, ...], ...]) -> LyapunovDesign:
    Q = np.array(Q_rows, dtype=float)
    n = Q.shape[0] // 2
    A = state_matrix(gains.kp, gains.kv, n)
    B = np.vstack([np.zeros((n, n)), np.eye(n)])
    eig_A = np.linalg.eigvals(A)
    eig_A = eig_A[np.lexsort((eig_A.imag, eig_A.real))]
    if not np.all(eig_A.real < 0):
        raise ScenarioError("gains", f"must make A Hurwitz (eigenvalues {eig_A})")
    P = solve_lyapunov(A, Q)
    eig_P = np.linalg.eigvalsh(P)
    residual = lyapunov_residual(A, P, Q)
    return LyapunovDesign(A=A, B=B, Q=Q, P=P, eig_A=eig_A, lam_min_P=float(eig_P[0]),
                          lam_max_P=float(eig_P[-1]),
                          lam_min_Q=float(np.linalg.eigvalsh(Q)[0]),
                          PB_norm=_frobenius(P @ B), residual=residual)


def _frobenius(M: np.ndarray) -> float:
    """‖M‖_F, the same bits in every process: the squares summed exactly rounded (NumPy's norm
    sums in an order that depends on the array's alignment, so its last bit can differ)."""
    return math.sqrt(math.fsum(float(v) * float(v) for v in np.asarray(M).ravel()))


@cached(maxsize=64)
def _cached_design(gains: Gains, Q_rows: tuple[tuple[float, ...], ...]) -> LyapunovDesign:
    return _design(gains, Q_rows)


def lyapunov_design(scenario: Scenario, *, Q: np.ndarray | None = None) -> LyapunovDesign:
    """A, B, P and their derived numbers for ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        Supplies k_p, k_v and Q.
    Q : (4, 4) ndarray or None
        Use this Q instead of the scenario's (the verification optimises Q).

    Returns
    -------
    LyapunovDesign
        Cached per (gains, Q); its arrays are read-only.

    Raises
    ------
    ScenarioError
        When A is not Hurwitz.

    Notes
    -----
    With k_p, k_v > 0 (the scenario enforces it) A is always Hurwitz; the check remains for
    designs built outside a scenario.
    """
    rows = scenario.theorem1.Q if Q is None else tuple(tuple(float(v) for v in r) for r in Q)
    return _cached_design(scenario.gains, rows)
