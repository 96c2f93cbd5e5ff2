"""Tightening the certificates' bound: γ of the Young step and the shape of Q.

:func:`optimise_gamma` chooses γ of the generalised Young step
‖x‖‖PB‖ε_N <= (γ/2)‖x‖² + ‖PB‖²ε_N²/(2γ) over a Pareto front of fits
(:func:`flnn_sym.certify.fits.pareto_front`), and :func:`optimise_Q` the shape of Q (hence P,
hence the controller) at fixed ‖PB‖_F. Every value they return is re-certified by the caller
(:mod:`flnn_sym.certify.certificates`): an optimiser only makes the bound tighter or looser,
never unsound.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize, minimize_scalar

from ..design.controller import ControllerDesign
from ..design.lyapunov_design import lyapunov_design, solve_lyapunov
from ..design.theorem import Theorem
from ..proof import exact
from ..scenario import Scenario, state_matrices
from .fits import WeightFit

__all__ = [
    "optimise_gamma",
    "optimise_Q",
]


def _thm1_bound_front(front: list[WeightFit], *, lam_min_Q: float, lam_max_P: float,
                      lam_min_P: float, PB_norm: float, kappa: float, nu: float, c0: float,
                      lam_max_F_inv: float, gamma: float) -> tuple[float, int]:
    best, best_j = math.inf, -1
    lam = min((lam_min_Q - gamma) / lam_max_P, kappa / lam_max_F_inv)
    if lam <= 0:
        return math.inf, -1
    for j, fit in enumerate(front):
        delta = 0.5 * kappa * fit.W_norm**2 + PB_norm**2 * fit.eps_N**2 / (2 * gamma) + nu * c0
        bound = math.sqrt(2 * delta / (lam * lam_min_P))
        if bound < best:
            best, best_j = bound, j
    return best, best_j


def optimise_gamma(front: list[WeightFit], *, lam_min_Q: float, lam_max_P: float,
                   lam_min_P: float, PB_norm: float, kappa: float, nu: float, c0: float,
                   lam_max_F_inv: float) -> tuple[float, int]:
    """γ of the generalised Young step minimising the ultimate bound on ‖x‖.

    Parameters
    ----------
    front : list of WeightFit
        The ‖W‖–ε_N trade-off (:func:`flnn_sym.certify.fits.pareto_front`).
    lam_min_Q, lam_max_P, lam_min_P, PB_norm, kappa, nu, c0, lam_max_F_inv : float
        The other constants of (18).

    Returns
    -------
    gamma : float
        The minimiser over (0, λ_min(Q)).
    index : int
        The fit of ``front`` that attains it.

    Notes
    -----
    ‖x‖‖PB‖ε_N <= (γ/2)‖x‖² + ‖PB‖²ε_N²/(2γ) for every γ > 0 (AM–GM), so
    λ(γ) = min{(λ_min(Q) − γ)/λ_max(P), κ/λ_max(F⁻¹)} and δ(γ) = ½κ‖W‖² + ‖PB‖²ε_N²/(2γ) +
    νc₀ give a sound bound √(2δ/(λλ_min(P))) for each γ; the paper's is γ = 1. A bounded
    scalar search (deterministic) over log γ.
    """
    kw = {"lam_min_Q": lam_min_Q, "lam_max_P": lam_max_P, "lam_min_P": lam_min_P,
          "PB_norm": PB_norm, "kappa": kappa, "nu": nu, "c0": c0,
          "lam_max_F_inv": lam_max_F_inv}

    def objective(log_gamma: float) -> float:
        return _thm1_bound_front(front, gamma=math.exp(log_gamma), **kw)[0]

    grid = np.linspace(math.log(lam_min_Q) - 8, math.log(lam_min_Q) - 1e-9, 200)
    values = [objective(g) for g in grid]
    i = int(np.argmin(values))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    res = minimize_scalar(objective, bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-10})
    log_gamma = float(res.x) if res.fun <= values[i] else float(grid[i])
    gamma = math.exp(log_gamma)
    return gamma, _thm1_bound_front(front, gamma=gamma, **kw)[1]


def _kron_Q(params: np.ndarray, A1: np.ndarray, PB_target: float) -> tuple[np.ndarray, ...]:
    """Q₁ ⊗ I₂ from (b, c), scaled so that ‖PB‖_F equals ``PB_target``; P₁ ⊗ I₂ with it."""
    b, c = params
    L = np.array([[1.0, 0.0], [c, math.exp(b)]])
    Q1 = L @ L.T
    P1 = solve_lyapunov(A1, Q1)
    scale = PB_target / (math.sqrt(2.0) * np.linalg.norm(P1[:, 1]))
    return np.kron(Q1 * scale, np.eye(2)), np.kron(P1 * scale, np.eye(2))


def optimise_Q(scenario: Scenario, design: ControllerDesign, *, theorem: Theorem,
               front: list[WeightFit] | None = None, delta2: float = 0.0) -> dict:
    """Q (hence P) minimising the guaranteed ultimate bound on ‖x‖ at fixed ‖PB‖_F.

    Parameters
    ----------
    scenario : Scenario
        Gains k_p, k_v and the scenario's Q (the starting point and ‖PB‖_F).
    design : ControllerDesign
        κ, ν, c₀, F (and κ₁, κ₂, Γ).
    theorem : Theorem
        ``thm1`` (with γ optimised over ``front`` at every Q) or ``thm2``.
    front : list of WeightFit or None
        The ‖W‖–ε_N trade-off (``thm1`` only).
    delta2 : float
        δ₂ of Theorem 2 (``thm2`` only; it does not depend on Q).

    Returns
    -------
    dict
        ``Q, P, gamma, index (the fit), bound`` of the optimum, and ``paper_bound``.

    Notes
    -----
    Scaling Q by α > 1 scales P and with it the adaptation and robust gains, and the bound
    falls without limit in α (for Theorem 1 towards √(‖PB‖²ε_N²/(γλλ_min(P))), for Theorem 2
    as 1/√α), so the search fixes ‖PB‖_F at the scenario's value: it changes the shape of Q,
    not the gains. A = A₁ ⊗ I₂ for two identical joints and the bound depends on Q only
    through eigenvalues, so Q = Q₁ ⊗ I₂ with Q₁ = LLᵀ, L = [[1, 0], [c, e^b]], searched by
    Nelder–Mead from the scenario's Q (deterministic). The final Q is re-solved and certified
    by the caller with the project's Lyapunov solver.
    """
    A, _ = state_matrices(scenario.gains)
    A1 = np.array([[0.0, 1.0], [-scenario.gains.kp, -scenario.gains.kv]])
    base = lyapunov_design(scenario)
    PB_target = base.PB_norm
    lam_min_F_inv, lam_max_F_inv = exact.inverse_eigenvalue_bounds(design.F)
    lam_min_G_inv, lam_max_G_inv = exact.inverse_eigenvalue_bounds(design.Gamma)

    def bound_of(Q: np.ndarray, P: np.ndarray) -> tuple[float, float, int]:
        eq = np.linalg.eigvalsh(Q)
        ep = np.linalg.eigvalsh(P)
        if theorem == Theorem.THM1:
            kw = {"lam_min_Q": float(eq[0]), "lam_max_P": float(ep[-1]),
                  "lam_min_P": float(ep[0]),
                  "PB_norm": float(np.linalg.norm(P @ np.vstack([np.zeros((2, 2)),
                                                                 np.eye(2)]))),
                  "kappa": design.kappa, "nu": design.nu, "c0": design.c0,
                  "lam_max_F_inv": lam_max_F_inv}
            gamma, j = optimise_gamma(front, **kw)
            return _thm1_bound_front(front, gamma=gamma, **kw)[0], gamma, j
        lam = min(float(eq[0]) / float(ep[-1]), design.kappa1 / lam_max_F_inv,
                  design.kappa2 / lam_max_G_inv)
        return math.sqrt(2 * delta2 / (lam * float(ep[0]))), 0.0, -1

    paper_bound = bound_of(base.Q, base.P)[0]
    Q0 = base.Q[::2, ::2]
    L0 = np.linalg.cholesky(Q0 / Q0[0, 0])
    x0 = np.array([math.log(L0[1, 1]), L0[1, 0]])

    def objective(params: np.ndarray) -> float:
        if not np.all(np.isfinite(params)) or abs(params[0]) > 20 or abs(params[1]) > 1e3:
            return math.inf
        Q, P = _kron_Q(params, A1, PB_target)
        return bound_of(Q, P)[0]

    res = minimize(objective, x0, method="Nelder-Mead",
                   options={"xatol": 1e-7, "fatol": 1e-10, "maxiter": 600})
    params = res.x if res.fun < objective(x0) else x0
    Q, _ = _kron_Q(params, A1, PB_target)
    Q = 0.5 * (Q + Q.T)
    P = lyapunov_design(scenario, Q=Q).P
    bound, gamma, j = bound_of(Q, P)
    return {"Q": Q, "P": P, "gamma": gamma, "index": j, "bound": bound,
            "paper_bound": paper_bound, "PB_norm": PB_target,
            "nelder_mead": {"iterations": int(res.nit), "success": bool(res.success)}}

