"""The fits of the certificates on the samples of S: the ideal weights W and ε_N, and η of (23).

The theorems assume an "ideal" weight matrix W and a bound ε_N >= ‖f − Wᵀφ‖ on a compact set
S (Theorem 1), or a bound ‖f‖ <= η = δ₁ + δ₂‖x‖ + δ₃‖x‖² (23) (Theorem 2); the paper does
not say how to obtain them. This module fits them on samples of S
(:mod:`flnn_sym.certify.samples`):

- :func:`fit_ideal_weights` chooses W to minimise δ of (18): min ½κ‖W‖²_F + ½ρ ε² subject
  to ‖f_k − Wᵀφ_k‖ <= ε at every sample (ρ = ‖PB‖²/γ), a convex quadratically constrained
  problem, solved with CasADi's IPOPT over a working set that grows until no sample is
  violated, with a Lagrangian dual bound that certifies optimality (the duality gap);
  :func:`pareto_front` traces the ‖W‖–ε_N trade-off over ρ.
- :func:`fit_eta` chooses δ₁, δ₂, δ₃ >= 0 of (23) to minimise ‖Δ‖² (hence δ₂ of Theorem 2)
  subject to ‖f_k‖ <= η(‖x_k‖) at every sample, with the same solver and dual check.

Soundness never rests on an optimiser: ε_N and η are re-evaluated for the returned W and δ
at every sample, so a sub-optimal solution only makes the bound looser. ε_N and η are
established on samples of S, not proven between them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..progress import Progress
from .samples import SampleSet

__all__ = [
    "FIT_TOL",
    "GAP_RTOL",
    "WeightFit",
    "EtaFit",
    "fit_ideal_weights",
    "fit_eta",
    "pareto_front",
]

FIT_TOL = 1e-9
"""Relative violation ‖f_k − Wᵀφ_k‖² <= s (1 + FIT_TOL) below which the working set stops
growing; ε_N itself is always the exact maximum over every sample for the returned W."""

GAP_RTOL = 1e-6
"""Largest accepted relative duality gap (primal − dual)/primal of a fit: the optimality check."""
_WORKING_BLOCK = 256
"""Samples added to the working set per iteration of a fit (the worst violators)."""

def _largest(values: np.ndarray, k: int) -> np.ndarray:
    """The indices of the ``k`` largest entries of a 1-D array, increasing.

    The same set as ``np.argsort(-values)[:k]``: a partial selection (``argpartition``,
    linear time) decides it when the k-th largest value is not tied with a value outside
    the selection; when it is (or it is NaN), which of the tied entries the sort keeps is
    the sort's own choice, so the full sort decides, as before.
    """
    n = values.size
    if k <= 0:
        return np.zeros(0, dtype=np.intp)
    if k >= n:
        return np.arange(n)
    neg = -values
    part = np.argpartition(neg, k - 1)
    if np.count_nonzero(neg <= neg[part[k - 1]]) != k:
        return np.sort(np.argsort(neg)[:k])
    return np.sort(part[:k])



@dataclass(frozen=True)
class WeightFit:
    """The ideal weights of Theorem 1 for one weight ρ = ‖PB‖²/γ.

    Parameters
    ----------
    W : (N, 2) ndarray
        The weights.
    eps_N : float
        max ‖f − Wᵀφ‖ over every sample and disturbance corner (exact for this W).
    argmax : dict
        Where the maximum sits (:meth:`flnn_sym.certify.samples.SampleSet.describe`).
    rho : float
        The weight ρ of ε² in the objective.
    kappa : float
        κ of (12).
    objective : float
        ½κ‖W‖² + ½ρ ε_N² (δ of (18) minus ν c₀).
    dual : float
        A Lagrangian lower bound on the optimum over all samples.
    gap : float
        (objective − dual)/objective.
    status : str
        IPOPT's return status of the last solve.
    iterations : int
        Working-set iterations.
    working_set : int
        Constraints in the last solve.
    optimal : bool
        IPOPT succeeded and gap <= :data:`GAP_RTOL`.

    Notes
    -----
    δ of (18) is ``objective`` + νc₀ for γ = ‖PB‖²/ρ.
    """

    W: np.ndarray
    eps_N: float
    argmax: dict
    rho: float
    kappa: float
    objective: float
    dual: float
    gap: float
    status: str
    iterations: int
    working_set: int
    optimal: bool

    @property
    def W_norm(self) -> float:
        """float : ‖W‖_F."""
        return float(np.linalg.norm(self.W))

    def summary(self) -> dict:
        """Return the fit as a JSON-ready dict.

        Returns
        -------
        dict
            Everything but W itself (``W_norm`` instead).

        Notes
        -----
        ``optimal`` is the optimality check.
        """
        return {"W_norm": self.W_norm, "eps_N": self.eps_N, "argmax": self.argmax,
                "rho": self.rho, "objective": self.objective, "dual_bound": self.dual,
                "relative_gap": self.gap, "solver": "ipopt", "status": self.status,
                "iterations": self.iterations, "working_set": self.working_set,
                "optimal": self.optimal}


def _ipopt(nlp: dict, name: str) -> ca.Function:
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.tol": 1e-12, "ipopt.constr_viol_tol": 1e-10, "ipopt.max_iter": 3000}
    return ca.nlpsol(name, "ipopt", nlp, opts)


def _weight_dual(phi: np.ndarray, f: np.ndarray, mu: np.ndarray, kappa: float,
                 rho: float) -> float:
    """min_W ½κ‖W‖² + Σ μ_k ‖f_k − Wᵀφ_k‖² with Σμ = ρ/2 (a lower bound on the optimum)."""
    total = mu.sum()
    if total <= 0:
        return 0.0
    mu = mu * (0.5 * rho / total)
    G = kappa * np.eye(phi.shape[0]) + 2 * (phi * mu) @ phi.T
    W = np.linalg.solve(G, 2 * (phi * mu) @ f.T)
    r = f - W.T @ phi
    return float(0.5 * kappa * np.sum(W**2) + np.sum(mu * np.sum(r**2, axis=0)))


def fit_ideal_weights(samples: SampleSet, *, kappa: float, rho: float,
                      W0: np.ndarray | None = None) -> WeightFit:
    """Ideal weights minimising δ of (18): min ½κ‖W‖² + ½ρ ε² s.t. ‖f_k − Wᵀφ_k‖ <= ε.

    Parameters
    ----------
    samples : SampleSet
        Samples of S.
    kappa : float
        κ of (12).
    rho : float
        ‖PB‖²/γ: the weight of ε_N² in δ(γ) = ½κ‖W‖² + ‖PB‖²ε_N²/(2γ) + νc₀.
    W0 : (N, 2) ndarray or None
        Warm start.

    Returns
    -------
    WeightFit
        W, ε_N (the exact maximum residual for W over every sample), where it sits, the
        dual bound and the duality gap.

    Notes
    -----
    With s = ε² the problem is a convex QCQP: min ½κ‖W‖² + ½ρ s s.t. ‖f_k − Wᵀφ_k‖² <= s.
    IPOPT solves it on a working set that starts with the largest ‖f‖ and grows by the
    worst violators until none exceeds s(1 + :data:`FIT_TOL`). For multipliers μ >= 0 with
    Σμ = ρ/2 (stationarity in s), g(μ) = min_W ½κ‖W‖² + Σμ_k‖f_k − Wᵀφ_k‖² (a ridge
    regression in closed form) is a lower bound on the optimum over every sample (weak
    duality; adding constraints only raises the optimum), so the relative gap bounds the
    sub-optimality of W.
    """
    N = samples.phi.shape[0]
    K = samples.size
    phi, f = samples.phi, samples.f                               # (N, K), (C, 2, K)

    def squared_residuals(W: np.ndarray) -> np.ndarray:          # (C·K,), corner-major
        return np.sum((f - (W.T @ phi)[None]) ** 2, axis=1).ravel()

    def columns(flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, k = np.divmod(flat, K)
        return phi[:, k], f[c, :, k].T

    if W0 is None:
        G = f.shape[0] * (phi @ phi.T) + 1e-9 * np.eye(N) * f.shape[0] * K
        W0 = np.linalg.solve(G, phi @ f.sum(axis=0).T)
    r2 = squared_residuals(W0)
    working = np.union1d(_largest(np.sum(f**2, axis=1).ravel(), _WORKING_BLOCK),
                         _largest(r2, _WORKING_BLOCK))
    W, s = W0, float(r2.max())
    status, iterations, mu = "", 0, np.zeros(0)
    while iterations < 200:
        iterations += 1
        Wsym = ca.SX.sym("W", N, 2)
        ssym = ca.SX.sym("s")
        phi_w, f_w = columns(working)
        R = ca.DM(f_w) - ca.mtimes(Wsym.T, ca.DM(phi_w))
        g = ca.sum1(R**2).T - ssym
        nlp = {"x": ca.vertcat(ca.vec(Wsym), ssym), "f": 0.5 * kappa * ca.sumsqr(Wsym)
               + 0.5 * rho * ssym, "g": g}
        solver = _ipopt(nlp, "flnn_verify_weight_fit")
        sol = solver(x0=np.concatenate([W.ravel(order="F"), [s]]), lbg=-ca.inf, ubg=0.0)
        status = solver.stats()["return_status"]
        xs = np.array(sol["x"]).ravel()
        W, s = xs[:2 * N].reshape((N, 2), order="F"), float(xs[-1])
        mu = np.maximum(np.array(sol["lam_g"]).ravel(), 0.0)
        r2 = squared_residuals(W)
        violators = np.flatnonzero(r2 > s * (1 + FIT_TOL))
        violators = violators[~np.isin(violators, working)]
        if violators.size == 0:
            break
        worst = violators[_largest(r2[violators], _WORKING_BLOCK)]
        working = np.union1d(working, worst)
    residual = samples.residuals(W)
    c, k = np.unravel_index(int(np.argmax(residual)), residual.shape)
    eps_N = float(residual[c, k])
    objective = 0.5 * kappa * float(np.sum(W**2)) + 0.5 * rho * eps_N**2
    dual = _weight_dual(*columns(working), mu, kappa, rho)
    gap = (objective - dual) / objective if objective > 0 else 0.0
    return WeightFit(W=W, eps_N=eps_N, argmax=samples.describe(c, k, eps_N), rho=float(rho),
                     kappa=float(kappa), objective=objective, dual=dual, gap=float(gap),
                     status=status, iterations=iterations, working_set=int(working.size),
                     optimal=bool(status == "Solve_Succeeded" and gap <= GAP_RTOL))


@dataclass(frozen=True)
class EtaFit:
    """The bound ‖f‖ <= η = δ₁ + δ₂‖x‖ + δ₃‖x‖² of (23) on S.

    Parameters
    ----------
    eta : (3,) ndarray
        δ₁, δ₂, δ₃ >= 0.
    tightest : dict
        The sample with the smallest slack η − ‖f‖
        (:meth:`flnn_sym.certify.samples.SampleSet.describe`; value = slack).
    worst_excess : float
        max (‖f‖ − η) over every sample (<= 0 when η holds on S).
    objective : float
        ½‖(δ₁, δ₂, δ₃)‖².
    dual : float
        A Lagrangian lower bound.
    gap : float
        Relative duality gap.
    status : str
        IPOPT's return status.
    iterations : int
        Working-set iterations.
    working_set : int
        Constraints in the last solve.
    optimal : bool
        IPOPT succeeded and gap <= :data:`GAP_RTOL`.

    Notes
    -----
    η of (23); ``worst_excess`` <= 0 means it holds at every sample of S.
    """

    eta: np.ndarray
    tightest: dict
    worst_excess: float
    objective: float
    dual: float
    gap: float
    status: str
    iterations: int
    working_set: int
    optimal: bool

    def summary(self) -> dict:
        """Return the fit as a JSON-ready dict.

        Returns
        -------
        dict
            δ₁…δ₃, the tightest sample, the gap and the solver status.

        Notes
        -----
        ``optimal`` is the optimality check.
        """
        return {"delta1": float(self.eta[0]), "delta2": float(self.eta[1]),
                "delta3": float(self.eta[2]), "tightest": self.tightest,
                "worst_excess": self.worst_excess, "objective": self.objective,
                "dual_bound": self.dual, "relative_gap": self.gap, "solver": "ipopt",
                "status": self.status, "iterations": self.iterations,
                "working_set": self.working_set, "optimal": self.optimal}


def fit_eta(samples: SampleSet) -> EtaFit:
    """δ₁, δ₂, δ₃ >= 0 of (23) minimising ‖Δ‖² subject to ‖f_k‖ <= η(‖x_k‖) on S.

    Parameters
    ----------
    samples : SampleSet
        Samples of S.

    Returns
    -------
    EtaFit
        The coefficients, raised if needed so that η >= ‖f‖ at every sample exactly.

    Notes
    -----
    δ₂ of Theorem 2 is ½κ₁‖W‖² + ½κ₂‖Δ‖² + ν with Δ = [δ₁, δ₂, δ₃, ‖W‖, c₀], so minimising
    δ₁² + δ₂² + δ₃² minimises it. A QP solved by IPOPT on a growing working set; the dual
    g(μ) = Σμ_k‖f_k‖ − ½‖max(0, Σμ_k v_k)‖², v_k = (1, ‖x_k‖, ‖x_k‖²), bounds the optimum.
    """
    norm_f = np.sqrt(np.sum(samples.f**2, axis=1)).max(axis=0)    # max over corners (convex)
    r = np.sqrt(np.sum(samples.x**2, axis=0))
    V = np.vstack([np.ones_like(r), r, r**2])
    working = np.argsort(-norm_f)[:_WORKING_BLOCK]
    working = np.union1d(working, np.argsort(-(norm_f / (1 + r + r**2)))[:_WORKING_BLOCK])
    eta = np.array([norm_f.max(), 0.0, 0.0])
    status, iterations, mu = "", 0, np.zeros(0)
    while iterations < 200:
        iterations += 1
        dsym = ca.SX.sym("eta", 3)
        g = ca.mtimes(ca.DM(V[:, working].T), dsym) - ca.DM(norm_f[working])
        solver = _ipopt({"x": dsym, "f": 0.5 * ca.sumsqr(dsym), "g": g},
                        "flnn_verify_eta_fit")
        sol = solver(x0=eta, lbg=0.0, ubg=ca.inf, lbx=0.0, ubx=ca.inf)
        status = solver.stats()["return_status"]
        eta = np.maximum(np.array(sol["x"]).ravel(), 0.0)
        mu = np.maximum(-np.array(sol["lam_g"]).ravel(), 0.0)
        excess = norm_f - eta @ V
        violators = np.flatnonzero(excess > FIT_TOL * norm_f)
        violators = violators[~np.isin(violators, working)]
        if violators.size == 0:
            break
        worst = violators[np.argsort(-excess[violators])][:_WORKING_BLOCK]
        working = np.union1d(working, worst)
    excess = norm_f - eta @ V
    if excess.max() > 0:   # raise δ₁ by the last rounding-level excess: η >= ‖f‖ exactly
        eta = eta.copy()
        eta[0] = math.nextafter(eta[0] + float(excess.max()), math.inf)
        excess = norm_f - eta @ V
    k = int(np.argmax(excess))
    corner = int(np.argmax(np.sqrt(np.sum(samples.f[:, :, k] ** 2, axis=1))))
    objective = 0.5 * float(eta @ eta)
    y = np.maximum(V[:, working] @ mu, 0.0)
    dual = float(mu @ norm_f[working] - 0.5 * y @ y)
    gap = (objective - dual) / objective if objective > 0 else 0.0
    return EtaFit(eta=eta, tightest=samples.describe(corner, k, -float(excess[k])),
                  worst_excess=float(excess.max()), objective=objective, dual=dual,
                  gap=float(gap), status=status, iterations=iterations,
                  working_set=int(working.size),
                  optimal=bool(status == "Solve_Succeeded" and gap <= GAP_RTOL))


def pareto_front(samples: SampleSet, *, kappa: float, rhos: np.ndarray) -> list[WeightFit]:
    """Ideal-weight fits for a range of weights ρ (the ‖W‖–ε_N trade-off).

    Parameters
    ----------
    samples : SampleSet
        Samples of S.
    kappa : float
        κ of (12).
    rhos : (J,) ndarray
        Weights ρ = ‖PB‖²/γ, increasing.

    Returns
    -------
    list of WeightFit
        One per ρ, each warm-started from the previous.

    Notes
    -----
    Every fit is an actual pair (W, ε_N(W)), so a bound computed from any of them is sound;
    :func:`flnn_sym.certify.tightening.optimise_gamma` and
    :func:`flnn_sym.certify.tightening.optimise_Q` search over the front. Its progress goes to
    :func:`flnn_sym.progress.current_log`.
    """
    progress = Progress("Pareto front of ‖W‖ and ε_N on the samples of S",
                        measure=f"of {len(rhos)} fits done")
    fits, W = [], None
    for rho in rhos:
        fit = fit_ideal_weights(samples, kappa=kappa, rho=float(rho), W0=W)
        fits.append(fit)
        W = fit.W
        progress.update(len(fits) / len(rhos))
    progress.close()
    return fits

