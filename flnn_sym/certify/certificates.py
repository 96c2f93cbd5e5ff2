"""The certificates of Theorems 1 and 2: every constant of (18) and of Theorem 2.

:func:`theorem1_certificate` and :func:`theorem2_certificate` assemble every constant of (18)
and of Theorem 2 from a fit (:mod:`flnn_sym.certify.fits`) or a proved η
(:mod:`flnn_sym.certify.eta_bound`) with outward rounding: λ_min(Q), λ_min(P), λ_min(F⁻¹) are
rounded down and λ_max(P), λ_max(F⁻¹), ‖PB‖_F up, each proved by exact rational arithmetic
(:mod:`flnn_sym.proof.exact`), so that the algebraic links of the chain hold exactly.
:func:`theorem1_numbers` and :func:`theorem2_numbers` evaluate λ, δ and the ultimate bounds
by the formulas that :mod:`flnn_sym.derivation.lyapunov` proves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from ..caches import cached
from ..derivation.lyapunov import theorem1_constants, theorem2_constants
from ..design.controller import DELTA_SIZE, ControllerDesign
from ..design.theorem import Theorem
from ..proof import exact
from ..scenario import Gains, state_matrices
from .fits import EtaFit, WeightFit

__all__ = [
    "Theorem1Certificate",
    "Theorem2Certificate",
    "theorem1_numbers",
    "theorem2_numbers",
    "theorem1_certificate",
    "theorem2_certificate",
]

_THM1_NAMES = {"lam_min_Q": "lambda_minQ", "lam_max_P": "lambda_maxP",
               "lam_min_P": "lambda_minP", "PB_norm": "PB", "c0": "c_0", "kappa": "kappa",
               "nu": "nu", "lam_max_F_inv": "lambda_maxFinv", "lam_min_F_inv": "lambda_minFinv",
               "W_norm": "W_norm", "eps_N": "epsilon_N", "gamma": "gamma"}
_THM2_NAMES = {"lam_min_Q": "lambda_minQ", "lam_max_P": "lambda_maxP",
               "lam_min_P": "lambda_minP", "kappa1": "kappa_1", "kappa2": "kappa_2",
               "nu": "nu", "lam_max_F_inv": "lambda_maxFinv", "lam_min_F_inv": "lambda_minFinv",
               "lam_max_Gamma_inv": "lambda_maxGammainv",
               "lam_min_Gamma_inv": "lambda_minGammainv", "W_norm": "W_norm",
               "Delta_norm": "Delta_norm"}


@cached(maxsize=2)
def _formulas(theorem: Theorem):
    """λ, δ and the bounds of :mod:`flnn_sym.derivation.lyapunov` (the proved ones), as float
    functions."""
    if theorem == Theorem.THM1:
        c, names, bounds = theorem1_constants(), _THM1_NAMES, ("x_bound", "W_tilde_bound")
    else:
        c, names = theorem2_constants(), _THM2_NAMES
        bounds = ("x_bound", "W_tilde_bound", "Delta_tilde_bound")
    args = [c["symbols"][name] for name in names.values()]
    lam_delta = sp.lambdify(args, [c["lam"], c["delta"]], modules="math")
    return lam_delta, sp.lambdify(args, [c[b] for b in bounds], modules="math"), bounds


def _evaluate_formulas(theorem: Theorem, values: dict) -> dict:
    names = _THM1_NAMES if theorem == Theorem.THM1 else _THM2_NAMES
    lam_delta, bound_fn, bounds = _formulas(theorem)
    args = [float(values[key]) for key in names]
    lam, delta = lam_delta(*args)
    out = {"lam": float(lam), "delta": float(delta)}
    if lam > 0:
        out.update({b: float(v) for b, v in zip(bounds, bound_fn(*args), strict=True)})
    else:
        out.update({b: math.inf for b in bounds})
    return out


def theorem1_numbers(*, lam_min_Q: float, lam_max_P: float, lam_min_P: float, PB_norm: float,
                     c0: float, kappa: float, nu: float, lam_max_F_inv: float,
                     lam_min_F_inv: float, W_norm: float, eps_N: float,
                     gamma: float = 1.0) -> dict:
    """λ, δ of (18) and the ultimate bounds of Theorem 1, with the generalised Young step.

    Parameters
    ----------
    lam_min_Q, lam_max_P, lam_min_P : float
        Eigenvalue bounds of Q and P.
    PB_norm : float
        ‖PB‖_F.
    c0 : float
        c₀ of (11).
    kappa, nu : float
        κ of (12), ν of (10).
    lam_max_F_inv, lam_min_F_inv : float
        Eigenvalue bounds of F⁻¹.
    W_norm, eps_N : float
        ‖W‖_F and ε_N.
    gamma : float
        γ of ‖x‖‖PB‖ε_N <= (γ/2)‖x‖² + ‖PB‖²ε_N²/(2γ); the paper's step is γ = 1.

    Returns
    -------
    dict
        ``lam, delta, x_bound, W_tilde_bound, applies, reason``.

    Notes
    -----
    The formulas are those :mod:`flnn_sym.derivation.lyapunov` proves (``theorem1_constants``),
    evaluated numerically: λ(γ) = min{(λ_min(Q) − γ)/λ_max(P), κ/λ_max(F⁻¹)},
    δ(γ) = ½κ‖W‖² + ‖PB‖²ε_N²/(2γ) + νc₀ (18), limsup ‖x‖ <= √(2δ/(λ λ_min(P))) and
    limsup ‖W̃‖ <= √(2δ/(λ λ_min(F⁻¹))) from (14) and (20). The theorem applies when
    λ_min(Q) > γ (λ_min(Q) > 1 for the paper's γ = 1).
    """
    values = dict(lam_min_Q=lam_min_Q, lam_max_P=lam_max_P, lam_min_P=lam_min_P,
                  PB_norm=PB_norm, c0=c0, kappa=kappa, nu=nu, lam_max_F_inv=lam_max_F_inv,
                  lam_min_F_inv=lam_min_F_inv, W_norm=W_norm, eps_N=eps_N, gamma=gamma)
    out = _evaluate_formulas(Theorem.THM1, values)
    applies = lam_min_Q > gamma and gamma > 0 and out["lam"] > 0
    out["applies"] = applies
    out["reason"] = "" if applies else (
        f"λ_min(Q) = {lam_min_Q:.6g} is not above γ = {gamma:g}, so λ = (λ_min(Q) − γ)/"
        f"λ_max(P) = {out['lam']:.6g} is not positive and (19) gives no decay")
    if not applies:
        out["x_bound"] = out["W_tilde_bound"] = math.inf
    return out


def theorem2_numbers(*, lam_min_Q: float, lam_max_P: float, lam_min_P: float,
                     kappa1: float, kappa2: float, nu: float, lam_max_F_inv: float,
                     lam_min_F_inv: float, lam_max_Gamma_inv: float,
                     lam_min_Gamma_inv: float, W_norm: float, Delta: np.ndarray) -> dict:
    """λ₂, δ₂ and the ultimate bounds of Theorem 2.

    Parameters
    ----------
    lam_min_Q, lam_max_P, lam_min_P : float
        Eigenvalue bounds of Q and P.
    kappa1, kappa2 : float
        κ₁ of (26), κ₂ of (27).
    nu : float
        ν of (25).
    lam_max_F_inv, lam_min_F_inv : float
        Eigenvalue bounds of F⁻¹.
    lam_max_Gamma_inv, lam_min_Gamma_inv : float
        Eigenvalue bounds of Γ⁻¹.
    W_norm : float
        ‖W‖_F.
    Delta : (5,) ndarray
        Δ = [δ₁, δ₂, δ₃, ‖W‖, c₀] of (23).

    Returns
    -------
    dict
        ``lam, delta, x_bound, W_tilde_bound, Delta_tilde_bound, applies, reason``.

    Notes
    -----
    The formulas of :mod:`flnn_sym.derivation.lyapunov` (``theorem2_constants``), evaluated
    numerically: λ₂ = min{λ_min(Q)/λ_max(P), κ₁/λ_max(F⁻¹), κ₂/λ_max(Γ⁻¹)},
    δ₂ = ½κ₁‖W‖² + ½κ₂‖Δ‖² + ν, from V̇ <= −λ₂V + δ₂ for V of (28), assuming Δ̂ᵀΨ >= 0 and
    ‖f‖ <= η on the region.
    """
    values = dict(lam_min_Q=lam_min_Q, lam_max_P=lam_max_P, lam_min_P=lam_min_P,
                  kappa1=kappa1, kappa2=kappa2, nu=nu, lam_max_F_inv=lam_max_F_inv,
                  lam_min_F_inv=lam_min_F_inv, lam_max_Gamma_inv=lam_max_Gamma_inv,
                  lam_min_Gamma_inv=lam_min_Gamma_inv, W_norm=W_norm,
                  Delta_norm=float(np.linalg.norm(Delta)))
    out = _evaluate_formulas(Theorem.THM2, values)
    out["applies"] = out["lam"] > 0
    out["reason"] = "" if out["applies"] else "λ₂ is not positive"
    return out


@dataclass(frozen=True)
class _Common:
    """Fields shared by both certificates (see :class:`Theorem1Certificate`)."""

    label: str
    Q: np.ndarray
    P: np.ndarray
    F: np.ndarray
    lam_min_Q: float
    lam_max_P: float
    lam_min_P: float
    PB_norm: float
    lam_max_F_inv: float
    lam_min_F_inv: float
    c0: float
    m: float
    nu: float
    W: np.ndarray
    lam: float
    delta: float
    x_bound: float
    W_tilde_bound: float
    applies: bool
    reason: str


@dataclass(frozen=True)
class Theorem1Certificate(_Common):
    """Every constant of (18), ready to check along trajectories.

    Parameters
    ----------
    label : str
        ``paper`` (γ = 1, the scenario's Q), ``gamma`` (γ optimised), ``spectral`` (the
        paper's W and ε_N with ‖PB‖₂, γ optimised) or ``Q+gamma``.
    Q : (4, 4) ndarray
        The Q the bound uses (AᵀP + PA = −Q must hold for the controller's P).
    P : (4, 4) ndarray
        The controller's P (V of (13)).
    F : (N, N) ndarray
        The controller's F (V of (13)).
    lam_min_Q, lam_max_P, lam_min_P : float
        Outward-rounded, exactly proved eigenvalue bounds.
    PB_norm : float
        Upper bound on ‖PB‖_F.
    lam_max_F_inv, lam_min_F_inv : float
        Eigenvalue bounds of F⁻¹.
    c0, m : float
        c₀, m of (11).
    nu : float
        ν of (10).
    W : (N, 2) ndarray
        The ideal weights.
    lam, delta : float
        λ and δ of (18).
    x_bound, W_tilde_bound : float
        Ultimate bounds on ‖x‖ and ‖W̃‖.
    applies : bool
        λ_min(Q) > γ.
    reason : str
        Why not, in words.
    kappa : float
        κ of (12).
    gamma : float
        γ of the Young step.
    eps_N : float
        The bound on ‖f − Wᵀφ‖ on S: proved (``proof["eps_N"]``) or, without a proof,
        the maximum on the samples of S.
    fit : dict
        :meth:`flnn_sym.certify.fits.WeightFit.summary`.
    proof : dict
        What is proved beyond the fit, by key: ``eps_N`` (:mod:`flnn_sym.proof.store`, a
        branch and bound over S) and ``certifiability`` (:mod:`flnn_sym.certify.certifiability`,
        whether any certificate of the form can close).
    scope : dict
        The set S the constants were proved on and its time domain
        (:func:`flnn_sym.verify.scope.scope_of`); empty outside :mod:`flnn_sym.verify`.

    Notes
    -----
    Built by :func:`theorem1_certificate`; :mod:`flnn_sym.verify` checks every claim in it.
    """

    kappa: float = 0.0
    gamma: float = 1.0
    eps_N: float = 0.0
    fit: dict = field(default_factory=dict)
    proof: dict = field(default_factory=dict)
    scope: dict = field(default_factory=dict)

    theorem = Theorem.THM1

    @property
    def W_norm(self) -> float:
        """float : ‖W‖_F."""
        return float(np.linalg.norm(self.W))

    def constants(self) -> dict:
        """Return every constant of (18) as a JSON-ready dict.

        Returns
        -------
        dict
            λ_min(Q), λ_max(P), λ_min(P), ‖PB‖, c₀, m, κ, ν, λ_max(F⁻¹), γ, ‖W‖, ε_N, λ, δ,
            the ultimate bounds and the fit.

        Notes
        -----
        The eigenvalue bounds are the outward-rounded ones the checks use.
        """
        return {"label": self.label, "gamma": self.gamma, "lam_min_Q": self.lam_min_Q,
                "lam_max_P": self.lam_max_P, "lam_min_P": self.lam_min_P,
                "PB_norm": self.PB_norm, "c0": self.c0, "m": self.m, "kappa": self.kappa,
                "nu": self.nu, "lam_max_F_inv": self.lam_max_F_inv,
                "lam_min_F_inv": self.lam_min_F_inv, "W_norm": self.W_norm,
                "eps_N": self.eps_N, "lam": self.lam, "delta": self.delta,
                "delta_over_lam": self.delta / self.lam if self.applies else None,
                "x_bound": self.x_bound if self.applies else None,
                "W_tilde_bound": self.W_tilde_bound if self.applies else None,
                "applies": self.applies, "reason": self.reason,
                "Q": [[float(v) for v in row] for row in self.Q], "fit": self.fit,
                **({"proof": self.proof} if self.proof else {})}


@dataclass(frozen=True)
class Theorem2Certificate(_Common):
    """Every constant of Theorem 2 (λ₂, δ₂ and (23)), ready to check along trajectories.

    Parameters
    ----------
    label : str
        ``paper`` (the scenario's Q) or ``Q`` (Q optimised).
    Q, P, F, lam_min_Q, lam_max_P, lam_min_P, PB_norm, lam_max_F_inv, lam_min_F_inv, c0, m,
    nu, W, lam, delta, x_bound, W_tilde_bound, applies, reason
        As in :class:`Theorem1Certificate` (λ, δ are λ₂, δ₂).
    kappa1, kappa2 : float
        κ₁ of (26), κ₂ of (27).
    Gamma : (5, 5) ndarray
        Γ of (27).
    lam_max_Gamma_inv, lam_min_Gamma_inv : float
        Eigenvalue bounds of Γ⁻¹.
    eta : (3,) ndarray
        δ₁, δ₂, δ₃ of (23).
    Delta : (5,) ndarray
        Δ = [δ₁, δ₂, δ₃, ‖W‖, c₀].
    Delta_tilde_bound : float
        Ultimate bound on ‖Δ̃‖.
    fit : dict
        :meth:`flnn_sym.certify.fits.EtaFit.summary` (or the proof's summary when η is proved).
    proof : dict
        What is proved beyond the fit, by key: ``eta``
        (:func:`flnn_sym.certify.eta_bound.prove_eta`:
        η of (23) for every x, the stated time domain and the stated arms).
    scope : dict
        The set S the constants were proved on and its time domain
        (:func:`flnn_sym.verify.scope.scope_of`); empty outside :mod:`flnn_sym.verify`.

    Notes
    -----
    Built by :func:`theorem2_certificate`; :mod:`flnn_sym.verify` checks every claim in it.
    """

    kappa1: float = 0.0
    kappa2: float = 0.0
    Gamma: np.ndarray = field(default_factory=lambda: np.eye(DELTA_SIZE))
    lam_max_Gamma_inv: float = 0.0
    lam_min_Gamma_inv: float = 0.0
    eta: np.ndarray = field(default_factory=lambda: np.zeros(3))
    Delta: np.ndarray = field(default_factory=lambda: np.zeros(DELTA_SIZE))
    Delta_tilde_bound: float = 0.0
    fit: dict = field(default_factory=dict)
    proof: dict = field(default_factory=dict)
    scope: dict = field(default_factory=dict)

    theorem = Theorem.THM2

    @property
    def W_norm(self) -> float:
        """float : ‖W‖_F."""
        return float(np.linalg.norm(self.W))

    def constants(self) -> dict:
        """Return every constant of Theorem 2 as a JSON-ready dict.

        Returns
        -------
        dict
            λ_min(Q), λ_max(P), λ_min(P), ‖PB‖, c₀, m, κ₁, κ₂, ν, λ_max(F⁻¹), λ_max(Γ⁻¹),
            δ₁…δ₃, ‖Δ‖, λ₂, δ₂, the ultimate bounds and the fit.

        Notes
        -----
        W = 0 minimises δ₂ (it enters only through ½κ₁‖W‖² and ‖Δ‖²).
        """
        return {"label": self.label, "lam_min_Q": self.lam_min_Q,
                "lam_max_P": self.lam_max_P, "lam_min_P": self.lam_min_P,
                "PB_norm": self.PB_norm, "c0": self.c0, "m": self.m,
                "kappa1": self.kappa1, "kappa2": self.kappa2, "nu": self.nu,
                "lam_max_F_inv": self.lam_max_F_inv, "lam_min_F_inv": self.lam_min_F_inv,
                "lam_max_Gamma_inv": self.lam_max_Gamma_inv,
                "lam_min_Gamma_inv": self.lam_min_Gamma_inv, "W_norm": self.W_norm,
                "eta": [float(v) for v in self.eta],
                "Delta": [float(v) for v in self.Delta],
                "Delta_norm": float(np.linalg.norm(self.Delta)), "lam": self.lam,
                "delta": self.delta, "delta_over_lam": self.delta / self.lam,
                "x_bound": self.x_bound, "W_tilde_bound": self.W_tilde_bound,
                "Delta_tilde_bound": self.Delta_tilde_bound, "applies": self.applies,
                "reason": self.reason, "Q": [[float(v) for v in row] for row in self.Q],
                "fit": self.fit, **({"proof": self.proof} if self.proof else {})}


def _matrix_constants(Q: np.ndarray, P: np.ndarray, F: np.ndarray, *, kp: float,
                      kv: float) -> dict:
    """The outward-rounded constants of the matrices; λ_min(Q) for the Q the stored P solves
    exactly (:func:`flnn_sym.proof.exact.lyapunov_rhs`), not only for the Q it was computed from."""
    lam_min_Q, _ = exact.eigenvalue_bounds(Q)
    A, B = state_matrices(Gains(kp=kp, kv=kv))
    lam_min_Q = exact.lower_eigenvalue_bound(exact.lyapunov_rhs(A, P), lam_min_Q)
    lam_min_P, lam_max_P = exact.eigenvalue_bounds(P)
    lam_min_F_inv, lam_max_F_inv = exact.inverse_eigenvalue_bounds(F)
    return {"lam_min_Q": lam_min_Q, "lam_max_P": lam_max_P, "lam_min_P": lam_min_P,
            "PB_norm": exact.frobenius_upper(P @ B), "lam_max_F_inv": lam_max_F_inv,
            "lam_min_F_inv": lam_min_F_inv}


def theorem1_certificate(*, design: ControllerDesign, Q: np.ndarray, fit: WeightFit,
                         gamma: float, label: str, eps_N: float | None = None,
                         proof: dict | None = None, spectral: bool = False
                         ) -> Theorem1Certificate:
    """Assemble the certificate of Theorem 1 for ``design`` from a weight fit.

    Parameters
    ----------
    design : ControllerDesign
        The controller (P, F, c₀, m, κ, ν).
    Q : (4, 4) ndarray
        The Q of the bound (normally the one P was solved for).
    fit : WeightFit
        W and ε_N.
    gamma : float
        γ of the Young step.
    label : str
        Name of this certificate.
    eps_N : float or None
        ε_N to use instead of the fit's (sampled) one: a proved bound for ``fit.W``.
    proof : dict or None
        What is proved beyond the fit (see :class:`Theorem1Certificate`).
    spectral : bool
        Bound the ε-step xᵀPBε <= ‖x‖‖PB‖ε_N with the spectral ‖PB‖₂ (the sharper
        analysis) instead of the paper's Frobenius ‖PB‖_F; both are proved exactly.

    Returns
    -------
    Theorem1Certificate
        All constants of (18).

    Notes
    -----
    Nothing here checks that P solves AᵀP + PA = −Q: :mod:`flnn_sym.verify` does, at every
    sample, so that a certificate for a different Q is caught rather than silently fixed.
    """
    mats = _matrix_constants(Q, design.P, design.F, kp=design.kp, kv=design.kv)
    proof = dict(proof or {})
    if spectral:
        B = np.vstack([np.zeros((2, 2)), np.eye(2)])
        mats["PB_norm"] = exact.spectral_upper(design.P @ B)
        proof["PB_norm"] = {"status": "proved", "direction": "upper", "kind": "spectral",
                            "method": "exact: PB_norm^2 I - (PB)^T PB is positive definite "
                                      "(Sylvester, flnn_sym.proof.exact), so PB_norm > ||PB||_2"}
    eps_N = fit.eps_N if eps_N is None else float(eps_N)
    numbers = theorem1_numbers(c0=design.c0, kappa=design.kappa, nu=design.nu,
                               W_norm=fit.W_norm, eps_N=eps_N, gamma=gamma, **mats)
    return Theorem1Certificate(label=label, Q=np.array(Q, dtype=float), P=design.P,
                               F=design.F, c0=design.c0, m=design.m, nu=design.nu,
                               W=fit.W, lam=numbers["lam"], delta=numbers["delta"],
                               x_bound=numbers["x_bound"],
                               W_tilde_bound=numbers["W_tilde_bound"],
                               applies=numbers["applies"], reason=numbers["reason"],
                               kappa=design.kappa, gamma=float(gamma), eps_N=eps_N,
                               fit=fit.summary(), proof=proof, **mats)


def theorem2_certificate(*, design: ControllerDesign, Q: np.ndarray, fit: EtaFit,
                         label: str, proof: dict | None = None) -> Theorem2Certificate:
    """Assemble the certificate of Theorem 2 for ``design`` from an η fit.

    Parameters
    ----------
    design : ControllerDesign
        The controller (P, F, Γ, c₀, m, κ₁, κ₂, ν).
    Q : (4, 4) ndarray
        The Q of the bound.
    fit : EtaFit or EtaBound
        δ₁, δ₂, δ₃ of (23): fitted on samples, or proved
        (:class:`flnn_sym.certify.eta_bound.EtaBound`).
    label : str
        Name of this certificate.
    proof : dict or None
        What is proved beyond the fit (see :class:`Theorem2Certificate`).

    Returns
    -------
    Theorem2Certificate
        λ₂, δ₂ and the ultimate bounds, with W = 0.

    Notes
    -----
    The proof of Theorem 2 holds for every W (ε = f − Wᵀφ is bounded by η + ‖W‖‖φ‖, which
    the robust term covers), and δ₂ grows with ‖W‖, so W = 0 gives the smallest bound.
    """
    mats = _matrix_constants(Q, design.P, design.F, kp=design.kp, kv=design.kv)
    lam_min_G_inv, lam_max_G_inv = exact.inverse_eigenvalue_bounds(design.Gamma)
    W = np.zeros((design.flnn.neurons, 2))
    Delta = np.array([*fit.eta, 0.0, design.c0])
    numbers = theorem2_numbers(
        lam_min_Q=mats["lam_min_Q"], lam_max_P=mats["lam_max_P"],
        lam_min_P=mats["lam_min_P"], kappa1=design.kappa1, kappa2=design.kappa2,
        nu=design.nu, lam_max_F_inv=mats["lam_max_F_inv"],
        lam_min_F_inv=mats["lam_min_F_inv"], lam_max_Gamma_inv=lam_max_G_inv,
        lam_min_Gamma_inv=lam_min_G_inv, W_norm=0.0, Delta=Delta)
    return Theorem2Certificate(
        label=label, Q=np.array(Q, dtype=float), P=design.P, F=design.F, c0=design.c0,
        m=design.m, nu=design.nu, W=W, lam=numbers["lam"], delta=numbers["delta"],
        x_bound=numbers["x_bound"], W_tilde_bound=numbers["W_tilde_bound"],
        applies=numbers["applies"], reason=numbers["reason"], kappa1=design.kappa1,
        kappa2=design.kappa2, Gamma=design.Gamma, lam_max_Gamma_inv=lam_max_G_inv,
        lam_min_Gamma_inv=lam_min_G_inv, eta=fit.eta, Delta=Delta,
        Delta_tilde_bound=numbers["Delta_tilde_bound"], fit=fit.summary(),
        proof=dict(proof or {}), **mats)

