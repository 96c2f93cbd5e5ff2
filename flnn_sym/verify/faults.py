"""Deliberately broken designs that the checks must reject, each naming its check."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..certify.certificates import theorem1_numbers
from ..design.controller import ControllerDesign, controller_design
from ..design.lyapunov_design import lyapunov_design
from ..design.theorem import Theorem
from ..model.paper import model_functions
from ..scenario import Scenario

__all__ = ["FAULTS", "EXPECTED", "fault_design", "fault_certificate"]

FAULTS = {
    "weight_sign": "the learning term of the weight law has its sign flipped: "
                   "Ŵ̇ = −Fφxᵀ PB − κFŴ instead of (12)",
    "P_other_Q": "the controller's P solves AᵀP + PA = −2Q, but the bound uses Q",
    "m_nominal": "m is taken from the nominal arm instead of the uncertainty box",
    "eps_underestimated": "ε_N (η for Theorem 2) is half the maximum residual on S",
    "lambda_no_minus_one": "λ = min{λ_min(Q)/λ_max(P), κ/λ_max(F⁻¹)}: the − 1 (γ) of "
                           "(λ_min(Q) − 1) is dropped",
    "disturbance": "the run is driven by 3× the largest disturbance the certificate covers",
}
"""Deliberately broken designs; each must be rejected (exit 1) with the right check named.
(``lambda_no_minus_one`` applies to Theorem 1 only.)"""

EXPECTED = {"weight_sign": "chain.15_16", "P_other_Q": "chain.eq15",
            "m_nominal": "assumption.m", "eps_underestimated": "assumption.eps_N",
            "lambda_no_minus_one": "chain.17_19", "disturbance": "assumption.in_S"}
"""The check that rejects each fault under Theorem 1."""


def fault_design(name: str | None, scenario: Scenario,
                 design: ControllerDesign) -> ControllerDesign:
    """The controller design with fault ``name`` injected (``P_other_Q``, ``m_nominal``).

    Parameters
    ----------
    name : str or None
        A key of :data:`FAULTS` or None.
    scenario : Scenario
        The scenario.
    design : ControllerDesign
        The sound design.

    Returns
    -------
    ControllerDesign
        ``design`` itself for a fault that does not change it.

    Notes
    -----
    ``m_nominal`` takes m = 1/max λ_max(M) over q₂ for the nominal arm.
    """
    if name == "P_other_Q":
        P = lyapunov_design(scenario, Q=2 * scenario.matrix("theorem1.Q")).P
        return controller_design(scenario, P=P, c0=design.c0, m=design.m)
    if name == "m_nominal":
        q2 = np.linspace(-np.pi, np.pi, 4001)
        M = model_functions().M.map(q2.size)(np.vstack([np.zeros_like(q2), q2]),
                                              scenario.robot_nominal.vector())
        M = np.array(M).reshape(2, q2.size, 2).transpose(1, 0, 2)
        m_nominal = 1.0 / float(np.linalg.eigvalsh(M)[:, -1].max())
        return controller_design(scenario, c0=design.c0, m=m_nominal)
    return design


def _eps_underestimated(certificate):
    if certificate.theorem == Theorem.THM1:
        eps = 0.5 * certificate.eps_N
        numbers = theorem1_numbers(
            lam_min_Q=certificate.lam_min_Q, lam_max_P=certificate.lam_max_P,
            lam_min_P=certificate.lam_min_P, PB_norm=certificate.PB_norm,
            c0=certificate.c0, kappa=certificate.kappa, nu=certificate.nu,
            lam_max_F_inv=certificate.lam_max_F_inv,
            lam_min_F_inv=certificate.lam_min_F_inv, W_norm=certificate.W_norm,
            eps_N=eps, gamma=certificate.gamma)
        return replace(certificate, eps_N=eps, delta=numbers["delta"],
                       x_bound=numbers["x_bound"], W_tilde_bound=numbers["W_tilde_bound"])
    eta = 0.5 * certificate.eta
    Delta = np.array([*eta, *certificate.Delta[3:]])
    delta = (0.5 * certificate.kappa1 * certificate.W_norm**2
             + 0.5 * certificate.kappa2 * float(Delta @ Delta) + certificate.nu)
    return replace(certificate, eta=eta, Delta=Delta, delta=delta,
                   x_bound=math.sqrt(2 * delta / (certificate.lam * certificate.lam_min_P)))


def fault_certificate(name: str | None, certificate):
    """The certificate with fault ``name`` injected (``eps_underestimated``,
    ``lambda_no_minus_one``).

    Parameters
    ----------
    name : str or None
        A key of :data:`FAULTS` or None.
    certificate : Theorem1Certificate or Theorem2Certificate
        The sound certificate.

    Returns
    -------
    Theorem1Certificate or Theorem2Certificate
        ``certificate`` itself for a fault that does not change it.

    Notes
    -----
    The bound is recomputed from the broken constant, so only the check can tell.
    """
    if name == "eps_underestimated":
        return _eps_underestimated(certificate)
    if name == "lambda_no_minus_one" and certificate.theorem == Theorem.THM1:
        lam = min(certificate.lam_min_Q / certificate.lam_max_P,
                  certificate.kappa / certificate.lam_max_F_inv)
        return replace(certificate, lam=lam,
                       x_bound=math.sqrt(2 * certificate.delta / (lam * certificate.lam_min_P)),
                       W_tilde_bound=math.sqrt(2 * certificate.delta
                                               / (lam * certificate.lam_min_F_inv)))
    return certificate
