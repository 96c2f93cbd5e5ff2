"""What a certificate covers, as data: its own set S and the claim that S supports.

Every certificate states the set its constants were proved on — the states x (a box of S or
every x), the arms (one point or a box), the disturbance amplitudes and the time domain — and
the claim it makes on that set. The claim follows from the time domain alone:

- ``ultimate bound``: every constant the bound rests on holds for every t >= 0 (η, or ε_N, on
  a symbolically checked period of q_d and τ_d), so the comparison bound (20) holds for all
  t >= 0 and with it limsup ‖x‖ <= √(2δ/(λ λ_min(P))) (and ‖W̃‖, ‖Δ̃‖);
- ``comparison bound on [0, T]``: some constant is proved on t ∈ [0, T] only (an aperiodic
  q_d or τ_d, or a period that could not be proved). The inequality (20),
  V(t) <= V(0) e^{−λt} + (δ/λ)(1 − e^{−λt}), is then a theorem for t ∈ [0, T] and nothing
  is claimed after T: no limsup, no ultimate bound.

:func:`scope_of` builds the scope of a certificate from its proofs; the certificate file
(:mod:`flnn_sym.verify.certificate_file`) writes it, and ``flnn-sym check-certificate``
refutes a file whose claim is wider than the domain of its proofs.
"""

from __future__ import annotations

import numpy as np

from ..scenario import PARAM_NAMES, Scenario

__all__ = ["EVERY_T", "HORIZON", "ULTIMATE", "ON_HORIZON", "scope_of", "claim_of",
           "claims_limsup", "time_text", "arms_text", "arm_in_scope"]

EVERY_T = "t >= 0"
"""The time domain of a constant proved for every t >= 0."""

HORIZON = "[0, T]"
"""The time domain of a constant proved for t in [0, T] only."""

ULTIMATE = "ultimate bound"
"""The claim of a certificate whose constants hold for every t >= 0: (20) for all t and the
limsup bounds."""

ON_HORIZON = "comparison bound on [0, T]"
"""The claim of a certificate with a constant proved on [0, T] only: (20) for t in [0, T]."""


def _time(domain: str, scenario: Scenario, period: float | None = None,
          reason: str = "") -> dict:
    if domain == EVERY_T:
        out = {"kind": EVERY_T}
        if period is not None:
            out["period"] = float(period)
        return out
    return {"kind": HORIZON, "t_final": float(scenario.simulation.t_final),
            **({"reason": reason} if reason else {})}


def _eta_time(proof: dict, scenario: Scenario) -> dict:
    """The time domain of a proved η (:meth:`flnn_sym.certify.eta_bound.EtaBound.as_dict`)."""
    domain = proof.get("domain", HORIZON)
    if domain == EVERY_T:
        return _time(EVERY_T, scenario)
    terms = proof.get("terms", {})
    aperiodic = [name for name, entry in (("q̇_d", terms.get("sup_dq_d")),
                                          ("q̈_d", terms.get("sup_ddq_d")))
                 if isinstance(entry, dict) and entry.get("domain") != EVERY_T]
    aperiodic += [f"τ_d{i + 1}" for i, entry in enumerate(terms.get("sup_tau_d", []))
                  if isinstance(entry, dict) and entry.get("domain") != EVERY_T]
    reason = (f"no period of {', '.join(aperiodic)} could be proved" if aperiodic
              else "no common period could be proved")
    return _time(HORIZON, scenario, reason=reason)


def scope_of(certificate, scenario: Scenario) -> dict:
    """The set S a certificate's constants were proved on, and the time domain.

    Parameters
    ----------
    certificate : Theorem1Certificate or Theorem2Certificate
        The certificate (its ``proof`` entries say what was proved where).
    scenario : Scenario
        The scenario (the x-box, the uncertainty box, the true arm, the disturbance range).

    Returns
    -------
    dict
        ``x`` (``{"kind": "every x"}`` or ``{"kind": "box", "half_widths": [...]}``),
        ``arm`` (``kind`` ``point`` or ``box``, ``names``, ``lower``, ``upper``),
        ``disturbance`` (``[[lo, hi], ...]`` per joint) and ``time`` (``kind`` ``t >= 0``,
        or ``[0, T]`` with ``t_final`` and, where known, the ``reason``).

    Notes
    -----
    A Theorem 2 certificate with a proved η covers every x; its arms and its time domain are
    those of the η proof. A Theorem 1 certificate covers the x-box of S; its arms are those
    of its ε_N proof (the true arm, or every arm of the box) and its time domain that of the
    proof (``[0, T]`` unless the proof covered every phase of periodic q_d and τ_d). Without
    a proof (ε_N or η on samples) the scope is the sampled S with the time domain ``[0, T]``.
    """
    proof = getattr(certificate, "proof", {}) or {}
    eta, eps = proof.get("eta"), proof.get("eps_N")
    if eta is not None and eta.get("global"):
        x = {"kind": "every x"}
        arms, time = eta.get("arms", "box"), _eta_time(eta, scenario)
    else:
        x = {"kind": "box", "half_widths": [float(v) for v in scenario.verify.x_box]}
        arms = eps.get("arms", "box") if eps else "box"
        kind = (eps or {}).get("time", {}).get("kind", "horizon")
        time = _time(EVERY_T if kind == "phases" else HORIZON, scenario,
                     reason="" if eps else "ε_N or η established on samples of [0, T]")
    if arms == "true":
        point = [float(v) for v in scenario.robot_true.vector()]
        arm = {"kind": "point", "names": list(PARAM_NAMES), "lower": point, "upper": point}
    else:
        box = scenario.uncertainty
        arm = {"kind": "box", "names": list(PARAM_NAMES),
               "lower": [float(v) for v in box.lower()],
               "upper": [float(v) for v in box.upper()]}
    disturbance = [[float(iv.lo), float(iv.hi)] for iv in scenario.verify.disturbance]
    return {"x": x, "arm": arm, "disturbance": disturbance, "time": time}


def claim_of(scope: dict) -> str:
    """The claim a scope supports: :data:`ULTIMATE` or :data:`ON_HORIZON`.

    Parameters
    ----------
    scope : dict
        From :func:`scope_of`.

    Returns
    -------
    str
        :data:`ULTIMATE` when the time domain is every t >= 0, else :data:`ON_HORIZON`.

    Notes
    -----
    A limsup needs every constant for every t >= 0; a bound on [0, T] does not.
    """
    return ULTIMATE if scope["time"]["kind"] == EVERY_T else ON_HORIZON


def claims_limsup(certificate) -> bool:
    """Whether a certificate claims a limsup (its scope's time domain is every t >= 0).

    Parameters
    ----------
    certificate : Theorem1Certificate or Theorem2Certificate
        With its ``scope``.

    Returns
    -------
    bool
        True for :data:`ULTIMATE`.

    Notes
    -----
    A certificate without a scope (built outside :mod:`flnn_sym.verify`) claims none.
    """
    scope = getattr(certificate, "scope", None)
    return bool(scope) and claim_of(scope) == ULTIMATE


def time_text(scope: dict) -> str:
    """The time domain in words.

    Parameters
    ----------
    scope : dict
        From :func:`scope_of`.

    Returns
    -------
    str
        ``every t >= 0`` or ``t in [0, T] only (reason)``.

    Notes
    -----
    Used in the checks' details and the summary lines.
    """
    time = scope["time"]
    if time["kind"] == EVERY_T:
        return "every t >= 0"
    reason = f" ({time['reason']})" if time.get("reason") else ""
    return f"t in [0, {time['t_final']:g}] only{reason}"


def arm_in_scope(scope: dict, p) -> bool:
    """Whether an arm lies in a scope's arm set (exact comparison of the floats).

    Parameters
    ----------
    scope : dict
        From :func:`scope_of`.
    p : array_like
        The arm, in :data:`~flnn_sym.scenario.PARAM_NAMES` order.

    Returns
    -------
    bool
        lower <= p <= upper, entry by entry.

    Notes
    -----
    A Monte Carlo run's arm is checked against a certificate only when it is in its set.
    """
    p = np.asarray(p, dtype=float)
    return bool(np.all(p >= np.asarray(scope["arm"]["lower"]))
                and np.all(p <= np.asarray(scope["arm"]["upper"])))


def arms_text(scope: dict) -> str:
    """The arm set in words.

    Parameters
    ----------
    scope : dict
        From :func:`scope_of`.

    Returns
    -------
    str
        ``every arm of the uncertainty box`` or ``for the simulated arm``.

    Notes
    -----
    The headline result is the one for every arm: the user does not know the true arm.
    """
    return ("every arm of the uncertainty box" if scope["arm"]["kind"] == "box"
            else "for the simulated arm")
