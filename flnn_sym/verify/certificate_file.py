"""The certificate file: every claim of a verification, re-checkable from the file alone.

``verify.json`` reports what was checked along the runs; ``certificate.json`` holds what a
second program needs to re-check the certificates from scratch (:mod:`flnn_sym.certify.recheck`,
``flnn-sym check-certificate``): the scenario itself (as TOML, with its content hash), and for
every certificate its own set S (x-set, arm set, disturbance set and time domain, as data),
the claim S supports (an ultimate bound for every t >= 0, or the comparison bound (20) on
[0, T] only), the ideal weights W, ε_N or η, the matrices P, Q, F (Γ), the gains and every
constant of (18) or of Theorem 2, each with its status, method and rounding direction.

Numbers are JSON floats (binary64, written so that they read back exactly). Every bound is
rounded outward in the direction its ``status`` entry states: a lower bound is at or below
the quantity it bounds, an upper bound at or above. λ, δ and the ultimate bounds are derived
in floating point from the other constants and then moved outward by :data:`DERIVED_RTOL`
(far more than the few roundings of their formulas; the ultimate bounds, which follow from
the moved λ and δ, by four times that), so that each follows from the rest.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np

from ..design.theorem import Theorem
from ..files import json_text, write_text
from ..scenario import Scenario, scenario_to_toml
from .results import VerifyReport
from .scope import claim_of, scope_of
from .verdict import jsonable

__all__ = ["FORMAT", "NUMBERS", "DERIVED_RTOL", "certificate_document", "write_certificate",
           "scenario_hash"]

FORMAT = "flnn_sym-certificate/2"
"""The ``format`` field of a certificate file."""

NUMBERS = ("Every number is a JSON float (binary64, read back exactly). Every bound is rounded "
           "outward in the direction its status entry states ('lower': at or below the "
           "quantity, 'upper': at or above it); lam, delta and the ultimate bounds are derived "
           "in floating point from the other constants and moved outward by 1e-12 relative (the "
           "ultimate bounds, derived from them, by 4e-12).")
"""The ``numbers`` field: how the numbers of the file are to be read."""

DERIVED_RTOL = 1e-12
"""Relative outward move of λ, δ and the ultimate bounds (their float formulas take a few
roundings of 2⁻⁵³ each; this is thousands of times more)."""

_PROVED_EIGEN = "exact rational Sylvester test of the shifted matrix (flnn_sym.proof.exact)"

_STATUS_COMMON = {
    "lam_min_Q": ("proved", _PROVED_EIGEN + ": Q - lam_min_Q I is positive definite", "lower"),
    "lam_max_P": ("proved", _PROVED_EIGEN + ": lam_max_P I - P is positive definite", "upper"),
    "lam_min_P": ("proved", _PROVED_EIGEN + ": P - lam_min_P I is positive definite", "lower"),
    "PB_norm": ("proved", "exact rational sum of squares of PB (flnn_sym.proof.exact)", "upper"),
    "lam_max_F_inv": ("proved", _PROVED_EIGEN + ": lam_max_F_inv F - I is positive definite",
                      "upper"),
    "lam_min_F_inv": ("proved", _PROVED_EIGEN + ": I - lam_min_F_inv F is positive definite",
                      "lower"),
    "c0": ("proved", "interval branch and bound of max ||I - M^-1||_F over the arm box and "
                     "q2 in [-pi, pi] (flnn_sym.certify.inertia)", "upper"),
    "m": ("proved", "interval branch and bound of 1/max lam_max(M) over the arm box and q2 "
                    "(flnn_sym.certify.inertia)", "lower"),
    "lam": ("derived", "formula of (18) from the constants above, moved outward", "lower"),
    "delta": ("derived", "formula of (18) from the constants above, moved outward", "upper"),
    "x_bound": ("derived", "sqrt(2 delta/(lam lam_min_P)), moved outward", "upper"),
    "W_tilde_bound": ("derived", "sqrt(2 delta/(lam lam_min_F_inv)), moved outward", "upper"),
}

_STATUS_THM1 = {
    "eps_N": ("sampled", "max of ||f - W^T phi|| over the samples of S (Sobol points, corners "
                         "of the boxes, local maximisation), at every corner of the "
                         "disturbance box; not proved between the samples (a certificate with "
                         "a proof says so here: status proved, with its method)", "upper"),
}

_STATUS_THM2 = {
    "eta": ("sampled", "least delta_1..3 with ||f|| <= delta_1 + delta_2 ||x|| + "
                       "delta_3 ||x||^2 at every sample of S; not proved between the samples",
            "upper"),
    "lam_max_Gamma_inv": ("proved", _PROVED_EIGEN + ": lam_max_Gamma_inv Gamma - I is "
                                                    "positive definite", "upper"),
    "lam_min_Gamma_inv": ("proved", _PROVED_EIGEN + ": I - lam_min_Gamma_inv Gamma is "
                                                    "positive definite", "lower"),
    "Delta_tilde_bound": ("derived", "sqrt(2 delta/(lam lam_min_Gamma_inv)), moved outward",
                          "upper"),
}


def _outward(value: float, direction: str, rtol: float = DERIVED_RTOL) -> float | None:
    """``value`` moved by ``rtol`` (relative) towards ``direction``; None if not finite."""
    value = float(value)
    if not math.isfinite(value):
        return None
    if direction == "lower":
        return math.nextafter(value - rtol * abs(value), -math.inf)
    return math.nextafter(value + rtol * abs(value), math.inf)


def _matrix(a) -> list:
    return [[float(v) for v in row] for row in np.atleast_2d(np.asarray(a, dtype=float))]


def _status(table: dict, proof: dict | None) -> dict:
    out = {name: {"status": s, "method": m, "direction": d} for name, (s, m, d) in table.items()}
    for name, entry in (proof or {}).items():
        out[name] = {**out.get(name, {}), **dict(entry)}
    return out


def _certificate_entry(controller, cv, scenario: Scenario) -> dict:
    """One certificate of one controller as the file's object, with its own S and claim."""
    cert = cv.certificate
    scope = getattr(cert, "scope", None) or scope_of(cert, scenario)
    theorem = Theorem(controller.theorem)
    if cv.design == "scenario" or controller.tightened is None:
        design = controller.design
    else:
        design = controller.tightened["design"]
    entry: dict = {"theorem": str(theorem.value), "name": cv.label, "design": cv.design,
                   "kp": float(design.kp), "kv": float(design.kv),
                   "W": _matrix(cert.W)}
    if theorem == Theorem.THM1:
        entry["eps_N"] = float(cert.eps_N)
        argmax = cert.fit.get("argmax") if isinstance(cert.fit, dict) else None
        if argmax:
            entry["eps_N_argmax"] = argmax
        entry.update({"kappa": float(cert.kappa), "gamma": float(cert.gamma)})
    else:
        entry["eta"] = [float(v) for v in cert.eta]
        entry.update({"Delta": [float(v) for v in cert.Delta], "kappa1": float(cert.kappa1),
                      "kappa2": float(cert.kappa2), "Gamma": _matrix(cert.Gamma),
                      "lam_max_Gamma_inv": float(cert.lam_max_Gamma_inv),
                      "lam_min_Gamma_inv": float(cert.lam_min_Gamma_inv)})
    entry.update({"P": _matrix(cert.P), "Q": _matrix(cert.Q), "F": _matrix(cert.F),
                  "nu": float(cert.nu), "c0": float(cert.c0), "m": float(cert.m)})
    for name in ("lam_min_Q", "lam_max_P", "lam_min_P", "PB_norm", "lam_max_F_inv",
                 "lam_min_F_inv"):
        entry[name] = float(getattr(cert, name))
    derived = ["lam", "delta", "x_bound", "W_tilde_bound"]
    if theorem == Theorem.THM2:
        derived.append("Delta_tilde_bound")
    table = {**_STATUS_COMMON, **(_STATUS_THM1 if theorem == Theorem.THM1 else _STATUS_THM2)}
    for name in derived:
        # the ultimate bounds follow from λ and δ, which are themselves moved by DERIVED_RTOL
        rtol = DERIVED_RTOL if name in ("lam", "delta") else 4 * DERIVED_RTOL
        entry[name] = (_outward(getattr(cert, name), table[name][2], rtol) if cert.applies
                       else None)
    entry["applies"] = bool(cert.applies)
    entry["S"] = scope
    entry["claim"] = claim_of(scope)
    entry["verdict"] = cv.verdict
    entry["status"] = _status(table, getattr(cert, "proof", None))
    return entry


def certificate_document(report: VerifyReport, scenario: Scenario) -> dict:
    """The content of ``certificate.json``.

    Parameters
    ----------
    report : VerifyReport
        From :func:`flnn_sym.verify.verify`.
    scenario : Scenario
        The scenario it verified (written into the file, so the file is self-contained).

    Returns
    -------
    dict
        ``format, numbers, scenario, scenario_toml, scenario_sha256`` and
        ``certificates``: one object per certificate of every controller (theorem, name,
        design, W, eps_N or eta, P, Q, F, the gains, every constant, its own ``S``
        (:func:`~flnn_sym.verify.scope.scope_of`: ``x``, ``arm``, ``disturbance``,
        ``time``), its ``claim``, verdict, status).

    Notes
    -----
    A constant's ``status`` is ``proved`` (exact or interval arithmetic), ``sampled``
    (established on samples of S only) or ``derived`` (by a formula from the others); a
    ``proof`` attribute of a certificate (a dict by constant) is merged into it.
    """
    certificates = [_certificate_entry(controller, cv, scenario)
                    for controller in report.controllers for cv in controller.certificates]
    text = scenario_to_toml(scenario)
    return jsonable({"format": FORMAT, "numbers": NUMBERS, "scenario": report.scenario,
                     "fault": report.fault, "scenario_toml": text,
                     "scenario_sha256": scenario_hash(text), "certificates": certificates})


def scenario_hash(text: str) -> str:
    """The content hash of a scenario: SHA-256 of its TOML (:func:`scenario_to_toml`).

    Parameters
    ----------
    text : str
        The scenario as written by :func:`~flnn_sym.scenario.scenario_to_toml`.

    Returns
    -------
    str
        The hex digest.

    Notes
    -----
    The same scenario gives the same TOML, hence the same hash, so a user can pin it.
    """
    return hashlib.sha256(text.encode()).hexdigest()


def write_certificate(report: VerifyReport, scenario: Scenario, *, out_dir: str | Path) -> Path:
    """Write ``out_dir/certificate.json`` atomically.

    Parameters
    ----------
    report : VerifyReport
        From :func:`flnn_sym.verify.verify`.
    scenario : Scenario
        The scenario it verified.
    out_dir : str or Path
        Output directory.

    Returns
    -------
    Path
        The file written.

    Notes
    -----
    Deterministic JSON (:func:`flnn_sym.files.json_text`); re-check it with
    ``flnn-sym check-certificate``.
    """
    return write_text(Path(out_dir) / "certificate.json",
                      json_text(certificate_document(report, scenario)))
