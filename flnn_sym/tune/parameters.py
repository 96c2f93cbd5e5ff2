"""The searched range of ``flnn-sym tune``: the free parameters, their coordinates, the gains.

Theorem 2's parameters (:data:`THM2_RANGES`), Theorem 1's (:data:`THM1_RANGES`) and, with
``--search-gains``, k_p and k_v (:data:`GAIN_RANGES`), mapped to the optimiser's (log)
coordinates and back; Q of a point from its shape; the scenario's own design as a point. The
gains of every point are checked by the scenario's rules (:func:`_gains_of`: positive, finite,
and :func:`flnn_sym.scenario.check_lyapunov` with the point's Q), so that a tuned design
always loads as a scenario. Light to import: the command line's parser reads these ranges.
"""

from __future__ import annotations

import math

import numpy as np

from ..scenario import Gains, Scenario, ScenarioError, check_lyapunov

__all__ = ["THM2_RANGES", "THM1_RANGES", "GAIN_RANGES", "GAIN_DIGITS", "GAIN_PAIRS",
           "GAIN_SHARE"]

THM2_RANGES = {
    "Q_shape_b": (-4.0, 4.0), "Q_shape_c": (-10.0, 10.0), "joint_weight": (0.05, 20.0),
    "Gamma": (0.1, 1e5), "kappa2": (1e-7, 10.0), "nu": (1e-3, 100.0), "F": (0.01, 1e3),
    "kappa1": (1e-4, 100.0),
}
"""The searched range of Theorem 2's free parameters. Q = λ_min(Q)·(Q₁ ⊗ D)/λ_min(Q₁ ⊗ D)
with Q₁ = LLᵀ, L = [[1, 0], [c, e^b]] (a Cholesky factor: every 2 × 2 shape) and
D = diag(1, joint_weight) (each joint its own weight). λ_min(Q) stays the scenario's: the map
(P, ν, Γ, F, κ₁, κ₂) → (αP, αν, Γ/α, F/α, ακ₁, ακ₂) leaves the closed loop (u_c of (25) and
the laws (26), (27)) and the bound √(2δ₂/(λ₂λ_min(P))) unchanged, so the scale of Q is no
degree of freedom. Γ = Γ·I₅ and F = F·I_N (the bound uses only λ_min(Γ) and λ_min(F), and
every larger eigenvalue only adds adaptation speed, hence torque). Searched in log
coordinates (b and c linearly)."""

THM1_RANGES = {"lam_min_Q": (1.5, 1e3)} | {
    key: THM2_RANGES[key] for key in ("Q_shape_b", "Q_shape_c", "joint_weight", "F", "nu")} | {
    "kappa": (1e-4, 10.0)}
"""The searched range of Theorem 1's free parameters (Q's shape, F and ν as for Theorem 2;
λ_min(Q) ≥ 1.5, since the theorem needs λ_min(Q) > 1 and the "− 1" of λ breaks the scale
invariance; κ)."""

GAIN_RANGES = {"kp": (1.0, 400.0), "kv": (2.0, 80.0)}
"""The searched range of the computed-torque gains of (4) with ``--search-gains`` (Theorem 2
only): k_p [1/s²] and k_v [1/s], in log coordinates, and within it only the pairs the scenario
itself accepts with the design's Q (:func:`flnn_sym.scenario.check_lyapunov`: P solved to the
residual :data:`flnn_sym.scenario.LYAP_RTOL`, κ(k_p, k_v)·cond(Q) within
:data:`flnn_sym.scenario.LYAPUNOV_CONDITION_MAX`). At the default Q = 10 I it refuses none of
a 40 × 40 log grid of the range (largest residual 5.9e-13, at k_p = 1, k_v = 80; k_p = 400,
k_v = 2 has κ = 4.0e4 and residual 2.7e-14). A pair the rule refuses counts as one without a
feasible design."""

GAIN_DIGITS = 3
"""Significant digits the searched gains are rounded to. η of (23) is proved once per rounded
pair (:func:`flnn_sym.certify.eta_bound.prove_eta`, 2–6 s each), so the optimiser's small steps
reuse the proof instead of proving it again."""

GAIN_PAIRS = 14
"""Default number of gain pairs the outer search (COBYLA over log k_p, log k_v) evaluates."""

GAIN_SHARE = 0.7
"""Share of the budget the gain search spends (split evenly over its gain pairs, each an
inner search over (Γ, ν) at that pair); the rest goes to the Pareto sweep of every design
parameter from the best pair."""

_LINEAR = ("Q_shape_b", "Q_shape_c")
"""The parameters searched linearly (every other one in log coordinates)."""


def _names(theorem: str) -> tuple[str, ...]:
    return tuple((THM2_RANGES if theorem == "thm2" else THM1_RANGES).keys())


def _ranges(theorem: str) -> dict:
    return THM2_RANGES if theorem == "thm2" else THM1_RANGES


def _to_unit(theorem: str, values: dict) -> np.ndarray:
    """Parameters → the optimiser's coordinates (log, or linear for the shape)."""
    out = []
    for name, (lo, hi) in _ranges(theorem).items():
        v = float(np.clip(values[name], lo, hi))
        out.append(v if name in _LINEAR else math.log(v))
    return np.array(out)


def _from_unit(theorem: str, z: np.ndarray, fixed: dict | None = None) -> dict:
    out = dict(fixed or {})
    for (name, (lo, hi)), v in zip(_ranges(theorem).items(), z, strict=True):
        value = float(v) if name in _LINEAR else math.exp(float(np.clip(v, -700, 700)))
        out[name] = float(np.clip(value, lo, hi))
    return out


def _bounds(theorem: str) -> list[tuple[float, float]]:
    return [(lo, hi) if name in _LINEAR else (math.log(lo), math.log(hi))
            for name, (lo, hi) in _ranges(theorem).items()]


def _Q_of(values: dict) -> np.ndarray:
    """Q = λ_min(Q)·(Q₁ ⊗ D)/λ_min(Q₁ ⊗ D), exactly symmetric."""
    L = np.array([[1.0, 0.0], [values["Q_shape_c"], math.exp(values["Q_shape_b"])]])
    Q = np.kron(L @ L.T, np.diag([1.0, values["joint_weight"]]))
    Q = values["lam_min_Q"] * Q / float(np.linalg.eigvalsh(Q)[0])
    return 0.5 * (Q + Q.T)


def _gains_of(scenario: Scenario, values: dict) -> Gains:
    """The gains of a design (``values`` kp, kv, else the scenario's), checked by the rules
    of the scenario's ``[gains]``: positive, finite, and the scenario's Lyapunov rule with
    the design's Q (:func:`flnn_sym.scenario.check_lyapunov`)."""
    kp, kv = (float(values.get(name, getattr(scenario.gains, name))) for name in ("kp", "kv"))
    for name, value in (("kp", kp), ("kv", kv)):
        if not (math.isfinite(value) and value > 0):
            raise ScenarioError(f"gains.{name}", f"must be positive and finite (got {value})")
    gains = Gains(kp=kp, kv=kv)
    check_lyapunov(gains, _Q_of(values))
    return gains


def _round_gains(kp: float, kv: float) -> tuple[float, float]:
    """(k_p, k_v) clipped into :data:`GAIN_RANGES` and rounded to :data:`GAIN_DIGITS`."""
    out = []
    for name, value in (("kp", kp), ("kv", kv)):
        lo, hi = GAIN_RANGES[name]
        out.append(float(f"{float(np.clip(value, lo, hi)):.{GAIN_DIGITS}g}"))
    return out[0], out[1]


def _paper_values(scenario: Scenario, theorem: str) -> dict:
    """The scenario's own design in the search's coordinates (the start of the search)."""
    Q = scenario.matrix("theorem1.Q")
    Q1, D = Q[::2, ::2], np.diag(Q)[:2]
    L = np.linalg.cholesky(Q1 / Q1[0, 0])
    values = {"lam_min_Q": float(np.linalg.eigvalsh(Q)[0]),
              "Q_shape_b": math.log(L[1, 1]), "Q_shape_c": float(L[1, 0]),
              "joint_weight": float(D[1] / D[0]),
              "F": float(np.linalg.eigvalsh(scenario.matrix("theorem1.F"))[0]),
              "nu": scenario.theorem1.nu, "kp": scenario.gains.kp, "kv": scenario.gains.kv}
    if theorem == "thm2":
        values.update({"Gamma": float(np.linalg.eigvalsh(scenario.matrix("theorem2.Gamma"))[0]),
                       "kappa2": scenario.theorem2.kappa2, "kappa1": scenario.theorem2.kappa1})
    else:
        values["kappa"] = scenario.theorem1.kappa
    return values


