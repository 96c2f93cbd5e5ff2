"""The provers of ``flnn-sym check-certificate``: ε_N re-proved, η re-derived, from scratch.

:func:`prove_eps_N` proves a file's ε_N >= ‖f − Wᵀφ‖ on all of S by a branch and bound
(:func:`flnn_sym.proof.prove_max`) that reads no stored proof; :func:`recheck_eta` re-derives
η of (23) from the scenario (:mod:`flnn_sym.certify.eta_bound`, no cache) when the file
claims it for every x, and compares it with the claim.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..progress import Progress, against_time_limit, announce, format_seconds
from ..proof import proof_set, prove_max, residual_objective
from ..proof.libm import libm_check
from ..scenario import Scenario
from ..verify.pipeline import true_arm_scenario
from ..verify.scope import EVERY_T
from ..verify.verdict import PROVED, VIOLATED
from .eta_bound import ETA_RTOL, _prove_eta
from .recheck_file import CertificateFileError, _Set
from .recheck_items import _no_disk_cache

__all__ = [
    "PROVE_SECONDS",
    "prove_eps_N",
    "recheck_eta",
]

PROVE_SECONDS = 600.0
"""Default time limit (per worker) of the branch and bound that re-proves a file's ε_N."""


def prove_eps_N(document_cert: dict, scenario: Scenario, S: _Set | None = None, *,
                seconds: float = PROVE_SECONDS, workers: int = 2) -> dict | None:
    """A proof of ε_N >= ‖f − Wᵀφ‖ on all of S, from scratch.

    Parameters
    ----------
    document_cert : dict
        The certificate's object of the file (its ``W`` and ``eps_N``).
    scenario : Scenario
        The scenario (f and φ; its ``[verify]`` box must be the file's S).
    S : _Set or None
        The file's S (x-box, arm box, disturbance range, horizon); None uses the scenario's.
    seconds : float
        Time limit per worker; 0 attaches no prover.
    workers : int
        Processes.

    Returns
    -------
    dict or None
        ``{"status": "proved", "method": ...}`` when a branch and bound over S
        (:func:`flnn_sym.proof.prove_max`, outward-rounded affine arithmetic, no stored
        proof) brings the upper bound down to the file's ε_N; ``{"status": "violated",
        "point": ...}`` when it finds a point above it; None when it ran out of time.

    Notes
    -----
    The branch and bound stops at the file's ε_N (not at a gap), so a claim with slack is
    proved sooner than the original proof. It models f independently of the CasADi path
    that built the certificate (:mod:`flnn_sym.proof.model`).
    """
    if seconds <= 0 or document_cert.get("theorem") != "thm1":
        return None
    if not libm_check().holds:
        return None
    if S is not None:
        if scenario.flnn.activation != "sigmoid":
            return None
        if np.array_equal(S.lower, S.upper):
            if not np.array_equal(S.lower, np.asarray(scenario.robot_true.vector())):
                return None
            scenario = true_arm_scenario(scenario)
        box = scenario.uncertainty
        if not (np.array_equal(np.asarray(box.lower()), S.lower)
                and np.array_equal(np.asarray(box.upper()), S.upper)):
            return None
        scenario = replace(scenario, simulation=replace(scenario.simulation,
                                                        t_final=float(S.t_final)),
                           verify=replace(scenario.verify,
                                          x_box=tuple(float(v) for v in S.x_box)))
    claim = float(document_cert["eps_N"])
    ps = proof_set(scenario, time="horizon")
    announce(f"check-certificate: {document_cert.get('theorem')}/{document_cert.get('name')}: "
             f"proving ε_N <= {claim:.4g} from scratch by branch and bound (minutes: at most "
             f"{format_seconds(seconds)} per worker, {workers} workers; nothing stored is "
             f"read, nothing is stored)")
    with Progress("ε_N branch and bound", measure="of S resolved", limit=seconds) as progress:
        with against_time_limit(progress, seconds):
            bound = prove_max(ps, residual_objective(document_cert["W"]), target=claim,
                              time_limit=seconds, workers=workers, max_boxes=10**9)
        progress.close(PROVED if bound.upper <= claim else VIOLATED if bound.lower > claim
                       else "not proved within its time limit")
    if bound.lower > claim:
        return {"status": VIOLATED, "point": bound.argmax, "value": bound.lower}
    if bound.upper <= claim:
        return {"status": PROVED,
                "method": f"branch and bound over S from scratch (flnn_sym.proof, affine "
                          f"arithmetic, no stored proof): ‖f − Wᵀφ‖ <= {bound.upper:.8g} "
                          f"<= ε_N on {ps.time.statement}; {bound.boxes} boxes, "
                          f"{bound.seconds:.0f} s"}
    return None


def recheck_eta(document_cert: dict, scenario: Scenario, S: _Set | None = None
                ) -> dict | None:
    """A proof of ‖f‖ <= η(‖x‖) = δ₁ + δ₂‖x‖ + δ₃‖x‖², when the file claims one for every x.

    Parameters
    ----------
    document_cert : dict
        The certificate's object of the file.
    scenario : Scenario
        The scenario.
    S : _Set or None
        The certificate's own S: its arm set (the box or the true arm) and its time domain
        (a claim for every t >= 0 is proved only when η re-derives for every t >= 0).

    Returns
    -------
    dict or None
        ``{"status": "proved", "method": ...}`` when the file says η holds for every x
        (status ``eta.global``) and η, re-derived from the scenario from scratch (no cache)
        by :mod:`flnn_sym.certify.eta_bound`, is at most the claimed one, entry by entry; else None.

    Notes
    -----
    The re-derivation repeats the structural bound and its branch and bounds; it does not
    read the file's suprema.
    """
    claim = _global_eta(document_cert)
    if claim is None:
        return None
    arms = claim["arms"]
    if S is not None:
        box, true_arm = scenario.uncertainty, np.asarray(scenario.robot_true.vector())
        if np.array_equal(S.lower, S.upper) and np.array_equal(S.lower, true_arm):
            arms = "true"
        elif np.array_equal(S.lower, box.lower()) and np.array_equal(S.upper, box.upper()):
            arms = "box"
        else:
            return None
        if not S.every_t:
            scenario = replace(scenario, simulation=replace(scenario.simulation,
                                                            t_final=float(S.t_final)))
    with _no_disk_cache():
        fresh = _prove_eta(scenario, arms=arms, rtol=ETA_RTOL, max_boxes=20_000)
    if S is not None and S.every_t and fresh.domain != EVERY_T:
        return None           # η re-derives on [0, T] only: a claim for every t is not proved
    claimed = np.asarray(document_cert["eta"], dtype=float)
    if np.all(claimed >= fresh.eta):
        return {"status": PROVED,
                "method": "re-derived from the scenario (flnn_sym.certify.eta_bound, no cache): "
                          f"η = "
                          f"({', '.join(f'{v:.6g}' for v in fresh.eta)}) <= the claim, for "
                          f"every x, {fresh.domain}, {arms} arm(s)"}
    return None


def _global_eta(document_cert: dict) -> dict | None:
    """The file's claim that η holds for every x (``status.eta.global``), if it makes one."""
    status = document_cert.get("status", {}).get("eta", {})
    if document_cert.get("theorem") != "thm2" or not status.get("global"):
        return None
    if status.get("arms") not in ("true", "box"):
        raise CertificateFileError("status.eta.arms", "must be 'true' or 'box' for a global η")
    return status


