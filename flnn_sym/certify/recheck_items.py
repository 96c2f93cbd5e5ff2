"""The re-checks of a certificate's constants, each by another code path than verify's.

- the matrices: Q_eff = −(AᵀP + PA) is formed *exactly* in rationals from the file's float P
  (A from k_p, k_v) and Q_eff − λ_min(Q)·I ≻ 0 decided exactly (:mod:`flnn_sym.proof.exact`);
  that P solves its Lyapunov equation for the file's Q, every other eigenvalue bound and
  ‖PB‖_F are decided exactly, a false one violated by a vector whose exact Rayleigh quotient
  breaks it;
- the claim's domain, the design (the scenario's gains, κ, ν, F, Γ) and the signs;
- c₀ and m, re-derived by the interval branch and bound of :mod:`flnn_sym.certify.inertia`
  with its disk and memory caches bypassed;
- λ, δ and the ultimate bounds, recomputed from the claimed constants in outward-rounded
  interval arithmetic (:mod:`mpmath`), and the closure in exact rationals.
"""

from __future__ import annotations

import math
import os
from contextlib import contextmanager
from fractions import Fraction

import mpmath
import numpy as np
from sympy.polys.matrices import DomainMatrix

from ..proof import exact
from ..scenario import PARAM_NAMES, Gains, ParamRange, Scenario, UncertaintyBox, state_matrices
from ..verify.scope import EVERY_T, HORIZON, ON_HORIZON, ULTIMATE
from ..verify.verdict import INCONCLUSIVE, NOT_CERTIFIABLE, PROVED, VIOLATED
from .inertia import inertia_bounds
from .recheck_file import CertificateFileError, _Set
from .recheck_results import RecheckItem

__all__ = [
    "LYAPUNOV_RTOL",
]

LYAPUNOV_RTOL = 1e-9
"""Largest exact residual max|AᵀP + PA + Q| / max|Q| accepted as "P solves its Lyapunov
equation" (a float solve leaves ~1e-15; a changed P leaves far more)."""



# --------------------------------------------------------------------------- exact matrices
def _to_float(M: DomainMatrix) -> np.ndarray:
    return np.array([[float(exact.as_fraction(v)) for v in row] for row in M.to_list()])


def _rayleigh(S: DomainMatrix, x: np.ndarray) -> Fraction:
    xs = exact.rational_matrix(np.asarray(x, dtype=float).reshape(-1, 1))
    return exact.as_fraction((xs.transpose() * S * xs).to_list()[0][0])


def _definite_item(id: str, S: DomainMatrix, claim: str) -> RecheckItem:
    """``claim`` holds iff the exact symmetric S is ≻ 0 (proved); violated by xᵀSx < 0."""
    if exact.is_positive_definite(S):
        return RecheckItem(id, PROVED, f"{claim}: decided exactly (Sylvester)")
    values, vectors = np.linalg.eigh(_to_float(S))
    x = vectors[:, 0]
    if _rayleigh(S, x) < 0:
        return RecheckItem(id, VIOLATED, f"{claim} is false: the exact xᵀ(·)x = "
                                        f"{float(_rayleigh(S, x)):.6g} < 0 at the vector x",
                           counterexample={"x": [float(v) for v in x]})
    return RecheckItem(id, INCONCLUSIVE, f"{claim}: the matrix is singular or too near it "
                                       f"(smallest eigenvalue ≈ {values[0]:.3g})")


def _symmetric_item(id: str, M: np.ndarray) -> RecheckItem | None:
    if exact.is_symmetric(M):
        return None
    i, j = np.unravel_index(int(np.argmax(np.abs(M - M.T))), M.shape)
    return RecheckItem(id, VIOLATED, f"{id} is not symmetric: entry ({i}, {j}) is {M[i, j]!r}"
                                    f", ({j}, {i}) is {M[j, i]!r}",
                       counterexample={"entry": [float(i), float(j)]})


def _state_matrix(kp: float, kv: float) -> DomainMatrix:
    """A of (9) (:func:`flnn_sym.design.lyapunov_design.state_matrices`), exact in rationals."""
    return exact.rational_matrix(state_matrices(Gains(kp=kp, kv=kv))[0])


def _matrix_items(c: dict) -> list[RecheckItem]:
    items = []
    matrices = [("P", c["P"]), ("Q", c["Q"]), ("F", c["F"])]
    if c["theorem"] == "thm2":
        matrices.append(("Gamma", c["Gamma"]))
    broken = [it for name, M in matrices if (it := _symmetric_item(name, M)) is not None]
    if broken:
        return broken
    A = _state_matrix(c["kp"], c["kv"])
    P = exact.rational_matrix(c["P"])
    lyap = A.transpose() * P + P * A                       # AᵀP + PA = −Q_eff
    residual = _to_float(lyap + exact.rational_matrix(c["Q"]))
    scale = float(np.abs(c["Q"]).max())
    rel = float(np.abs(residual).max()) / scale
    if rel <= LYAPUNOV_RTOL:
        items.append(RecheckItem("lyapunov", PROVED, f"P solves AᵀP + PA = −Q: exact residual "
                                                     f"{rel:.2g} of max|Q| "
                                                     f"(<= {LYAPUNOV_RTOL:g})"))
    else:
        i, j = np.unravel_index(int(np.argmax(np.abs(residual))), residual.shape)
        items.append(RecheckItem("lyapunov", VIOLATED,
                                 f"P does not solve AᵀP + PA = −Q for the file's Q: exact "
                                 f"residual {residual[i, j]:.6g} at ({i}, {j}), {rel:.3g} of "
                                 f"max|Q|", counterexample={"entry": [float(i), float(j)],
                                                            "residual": float(residual[i, j])}))
    Q_eff = lyap * exact.rational(-1)
    items.append(_definite_item("lam_min_Q", exact.shifted(Q_eff, shift=-Fraction(
        c["lam_min_Q"])), f"λ_min(−(AᵀP + PA)) > lam_min_Q = {c['lam_min_Q']!r}"))
    items.append(_definite_item("lam_max_P", exact.shifted(P, scale=-1, shift=Fraction(
        c["lam_max_P"])), f"λ_max(P) < lam_max_P = {c['lam_max_P']!r}"))
    items.append(_definite_item("lam_min_P", exact.shifted(P, shift=-Fraction(
        c["lam_min_P"])), f"λ_min(P) > lam_min_P = {c['lam_min_P']!r}"))
    PB_sq = sum((Fraction(float(v)) ** 2 for v in c["P"][:, 2:4].ravel()), Fraction(0))
    # the ε-step needs PB_norm >= ‖PB‖₂ (implied by ‖PB‖_F <= PB_norm, the paper's form)
    if PB_sq <= Fraction(c["PB_norm"]) ** 2:
        items.append(RecheckItem("PB_norm", PROVED, f"‖PB‖_F² = {float(PB_sq):.17g} <= "
                                                    f"PB_norm² exactly (so ‖PB‖₂ <= PB_norm)"))
    else:
        PB = exact.rational_matrix(c["P"][:, 2:4])
        items.append(_definite_item("PB_norm", exact.shifted(
            PB.transpose() * PB, scale=-1, shift=Fraction(c["PB_norm"]) ** 2),
            f"‖PB‖₂ < PB_norm = {c['PB_norm']!r} (PB_norm² I − (PB)ᵀPB ≻ 0; ‖PB‖_F² = "
            f"{float(PB_sq):.17g} is above PB_norm², the spectral form)"))
    inverse = [("F", c["F"], "lam_max_F_inv", "lam_min_F_inv")]
    if c["theorem"] == "thm2":
        inverse.append(("Gamma", c["Gamma"], "lam_max_Gamma_inv", "lam_min_Gamma_inv"))
    for name, M, hi_key, lo_key in inverse:
        items.append(_definite_item(hi_key, exact.shifted(M, scale=Fraction(c[hi_key]),
                                                          shift=-1),
                                    f"λ_max({name}⁻¹) < {hi_key} = {c[hi_key]!r}"))
        items.append(_definite_item(lo_key, exact.shifted(M, scale=-Fraction(c[lo_key]),
                                                          shift=1),
                                    f"λ_min({name}⁻¹) > {lo_key} = {c[lo_key]!r}"))
    return items


# --------------------------------------------------------------------------- claim and S
def _claim_item(c: dict, S: _Set) -> RecheckItem:
    """The certificate's claim is no wider than the domain of its proofs: an ultimate bound
    (a limsup, every t >= 0) needs S's time domain and every proof it rests on (η, or ε_N)
    to cover every t >= 0; a claim on [0, T] needs nothing more."""
    where = "claim"
    claim = c["raw"].get("claim")
    if claim not in (ULTIMATE, ON_HORIZON):
        raise CertificateFileError(f"certificates[{c['index']}].claim",
                                   f"must be {ULTIMATE!r} or {ON_HORIZON!r}")
    if claim == ON_HORIZON:
        return RecheckItem(where, PROVED, "claims the comparison bound (20) on "
                                          f"[0, {S.t_final:g}] only (no limsup)")
    status = c["raw"].get("status", {})
    narrower = []
    if not S.every_t:
        narrower.append(f"S.time is {HORIZON}")
    if c["theorem"] == "thm2":
        domain = status.get("eta", {}).get("domain")
        if domain != EVERY_T:
            narrower.append(f"status.eta.domain is {domain!r}")
    else:
        kind = status.get("eps_N", {}).get("time", {}).get("kind")
        if kind != "phases":
            narrower.append(f"status.eps_N.time.kind is {kind!r} (every t >= 0 needs "
                            f"'phases')")
    if narrower:
        return RecheckItem(where, VIOLATED,
                           f"the claim '{ULTIMATE}' (a limsup, every t >= 0) is wider than "
                           f"its proofs' domain: {'; '.join(narrower)}")
    return RecheckItem(where, PROVED, f"claims '{ULTIMATE}'; S and the proofs it rests on "
                                      f"cover every t >= 0")


def _design_items(c: dict, scenario: Scenario, S: _Set) -> list[RecheckItem]:
    """The certificate is for the scenario's controller, and S is the scenario's set."""
    expected = {"kp": scenario.gains.kp, "kv": scenario.gains.kv, "nu": scenario.theorem1.nu}
    matrices = {"F": scenario.matrix("theorem1.F")}
    if c["theorem"] == "thm1":
        expected["kappa"] = scenario.theorem1.kappa
    else:
        expected.update({"kappa1": scenario.theorem2.kappa1, "kappa2": scenario.theorem2.kappa2})
        matrices["Gamma"] = scenario.matrix("theorem2.Gamma")
    wrong = [f"{k} = {c[k]!r} (the scenario's {float(v)!r})" for k, v in expected.items()
             if c[k] != float(v)]
    wrong += [f"{k} differs from the scenario's" for k, v in matrices.items()
              if not np.array_equal(c[k], np.asarray(v, dtype=float))]
    items = []
    if wrong:
        items.append(RecheckItem("design", VIOLATED, "not the scenario's controller: "
                                 + "; ".join(wrong)))
    else:
        items.append(RecheckItem("design", PROVED, "gains, κ, ν and F (Γ) are the scenario's"))
    box = scenario.uncertainty
    true_arm = np.asarray(scenario.robot_true.vector(), dtype=float)
    arms_ok = ((np.array_equal(S.lower, box.lower()) and np.array_equal(S.upper, box.upper()))
               or (np.array_equal(S.lower, true_arm) and np.array_equal(S.upper, true_arm)))
    same = (arms_ok
            and (S.every_x or np.array_equal(S.x_box,
                                             np.asarray(scenario.verify.x_box, dtype=float)))
            and np.array_equal(S.disturbance, [[iv.lo, iv.hi] for iv in
                                               scenario.verify.disturbance])
            and (S.every_t or S.t_final == float(scenario.simulation.t_final)))
    items.append(RecheckItem("S", PROVED if same else INCONCLUSIVE,
                             "S is the scenario's set (its box of arms or its true arm)"
                             if same else
                             "S differs from the scenario's [verify] set, uncertainty box "
                             "and true arm; the claims are re-checked on the file's S"))
    must = ["nu", "m", "lam_min_P", "lam_min_F_inv"] + (
        ["gamma", "kappa"] if c["theorem"] == "thm1" else
        ["kappa1", "kappa2", "lam_min_Gamma_inv"])
    wrong = [k for k in must if not c[k] > 0] + (["c0"] if c["c0"] < 0 else [])
    items.append(RecheckItem("signs", VIOLATED if wrong else PROVED,
                             f"must be positive (c0: >= 0) and is not: {', '.join(wrong)}"
                             if wrong else f"{', '.join(must)} > 0 and c0 >= 0"))
    return items


@contextmanager
def _no_disk_cache():
    old = os.environ.get("FLNN_SYM_CACHE_DIR")
    os.environ["FLNN_SYM_CACHE_DIR"] = "off"
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("FLNN_SYM_CACHE_DIR", None)
        else:
            os.environ["FLNN_SYM_CACHE_DIR"] = old


def _inertia(S: _Set):
    """c₀ and m over the file's arm box, recomputed (no memory or disk cache)."""
    box = UncertaintyBox(**{n: ParamRange(lo=float(lo), hi=float(hi)) for n, lo, hi
                            in zip(PARAM_NAMES, S.lower, S.upper, strict=True)})
    with _no_disk_cache():
        return inertia_bounds.__wrapped__(box)


def _inertia_point(argmax: tuple, S: _Set) -> dict:
    """Where an extreme of the inertia bounds is attained: cos q₂ and the varying arm."""
    return {"cos_q2": float(argmax[0]),
            "arm": {PARAM_NAMES[int(i)]: float(v) for i, v in zip(S.varying, argmax[1:],
                                                                   strict=True)}}


def _inertia_items(c: dict, bounds, S: _Set) -> list[RecheckItem]:
    items = []
    if c["c0"] >= bounds.c0:
        items.append(RecheckItem("c0", PROVED, f"c0 = {c['c0']!r} >= the re-derived bound "
                                               f"{bounds.c0!r} (interval branch and bound)"))
    elif c["c0"] < bounds.c0_sampled * (1 - 1e-9):
        point = _inertia_point(bounds.frobenius_sq.argmax, S)
        items.append(RecheckItem("c0", VIOLATED, f"c0 = {c['c0']!r} < ‖I − M⁻¹‖_F = "
                                                f"{bounds.c0_sampled!r} attained on the box",
                                 counterexample={**point, "value": float(bounds.c0_sampled)}))
    else:
        items.append(RecheckItem("c0", INCONCLUSIVE, f"c0 = {c['c0']!r} lies between the "
                                                   f"attained {bounds.c0_sampled!r} and the "
                                                   f"proved {bounds.c0!r}"))
    if c["m"] <= bounds.m:
        items.append(RecheckItem("m", PROVED, f"m = {c['m']!r} <= the re-derived bound "
                                              f"{bounds.m!r} (interval branch and bound)"))
    elif c["m"] > bounds.m_sampled * (1 + 1e-9):
        point = _inertia_point(bounds.lam_max_M.argmax, S)
        items.append(RecheckItem("m", VIOLATED, f"m = {c['m']!r} > 1/λ_max(M) = "
                                               f"{bounds.m_sampled!r} attained on the box",
                                 counterexample={**point, "value": float(bounds.m_sampled)}))
    else:
        items.append(RecheckItem("m", INCONCLUSIVE, f"m = {c['m']!r} lies between the proved "
                                                  f"{bounds.m!r} and the attained "
                                                  f"{bounds.m_sampled!r}"))
    return items


# --------------------------------------------------------------------------- λ, δ, bounds
_iv = mpmath.iv


def _derived_item(id: str, claim: float | None, value, direction: str) -> RecheckItem:
    """``claim`` against the enclosure ``value``: ``lower`` claims must be <= it."""
    lo, hi = float(value.a), float(value.b)
    if claim is None:
        return RecheckItem(id, INCONCLUSIVE, f"no {id} is claimed (the theorem does not apply)")
    text = f"{id} = {claim!r}, recomputed in [{lo!r}, {hi!r}]"
    if direction == "lower":
        safe, wrong = value.a >= claim, value.b < claim
    else:
        safe, wrong = value.b <= claim, value.a > claim
    if safe:
        return RecheckItem(id, PROVED, text + " (interval arithmetic)")
    if wrong:
        side = "above" if direction == "lower" else "below"
        return RecheckItem(id, VIOLATED, text + f": the claim is {side} it",
                           counterexample={"recomputed": [lo, hi], "claimed": claim})
    return RecheckItem(id, INCONCLUSIVE, text + ": within rounding of the claim")


def _derived_items(c: dict) -> list[RecheckItem]:
    v = {k: _iv.mpf(c[k]) for k in ("lam_min_Q", "lam_max_P", "lam_min_P", "PB_norm",
                                    "lam_max_F_inv", "lam_min_F_inv", "nu", "c0")}
    W_sq = sum((_iv.mpf(float(w)) ** 2 for w in c["W"].ravel()), _iv.mpf(0))
    if c["theorem"] == "thm1":
        gamma, kappa, eps = _iv.mpf(c["gamma"]), _iv.mpf(c["kappa"]), _iv.mpf(c["eps_N"])
        a, b = (v["lam_min_Q"] - gamma) / v["lam_max_P"], kappa / v["lam_max_F_inv"]
        lam = _iv.mpf([min(a.a, b.a), min(a.b, b.b)])
        delta = kappa * W_sq / 2 + v["PB_norm"] ** 2 * eps ** 2 / (2 * gamma) + v["nu"] * v["c0"]
        floors = [("x_bound", v["lam_min_P"]), ("W_tilde_bound", v["lam_min_F_inv"])]
    else:
        k1, k2 = _iv.mpf(c["kappa1"]), _iv.mpf(c["kappa2"])
        parts = [v["lam_min_Q"] / v["lam_max_P"], k1 / v["lam_max_F_inv"],
                 k2 / _iv.mpf(c["lam_max_Gamma_inv"])]
        lam = _iv.mpf([min(p.a for p in parts), min(p.b for p in parts)])
        Delta_sq = sum((_iv.mpf(float(e)) ** 2 for e in c["eta"]), _iv.mpf(0)) + W_sq \
            + v["c0"] ** 2
        delta = k1 * W_sq / 2 + k2 * Delta_sq / 2 + v["nu"]
        floors = [("x_bound", v["lam_min_P"]), ("W_tilde_bound", v["lam_min_F_inv"]),
                  ("Delta_tilde_bound", _iv.mpf(c["lam_min_Gamma_inv"]))]
    items = [_derived_item("lam", c["lam"], lam, "lower"),
             _derived_item("delta", c["delta"], delta, "upper")]
    if c["lam"] is None or c["delta"] is None or c["lam"] <= 0:
        items.append(RecheckItem("applies", INCONCLUSIVE, "λ is not positive: no bound follows"))
        return items
    lam_c, delta_c = _iv.mpf(c["lam"]), _iv.mpf(c["delta"])
    for key, floor in floors:
        items.append(_derived_item(key, c[key], _iv.sqrt(2 * delta_c / (lam_c * floor)),
                                   "upper"))
    return items


def _closure_item(c: dict, scenario: Scenario, S: _Set, *, eta_proved: bool = False
                  ) -> RecheckItem:
    """{V <= max(V(0), δ/λ)} projected on x inside the x-box of S, exactly (automatic when η
    is proved for every x: S then has no x-box)."""
    if c["lam"] is None or c["delta"] is None or c["lam"] <= 0:
        return RecheckItem("closure", INCONCLUSIVE, "no λ > 0: no region to close")
    if eta_proved:
        return RecheckItem("closure", PROVED, "η is proved for every x, so S has no x-box and "
                                              "every sublevel set of V lies in it")
    x0 = np.array([*scenario.initial.e, *scenario.initial.de], dtype=float)
    P = exact.rational_matrix(c["P"])
    xq = exact.rational_matrix(x0.reshape(-1, 1))
    V0 = exact.as_fraction((xq.transpose() * P * xq).to_list()[0][0]) / 2
    W = exact.rational_matrix(c["W"])                      # W̃(0) = W − Ŵ(0), Ŵ(0) = 0
    Y = exact.solve(c["F"], c["W"])
    V0 += sum((exact.as_fraction(a) * exact.as_fraction(b) for a, b in
               zip(W.to_list_flat(), Y.to_list_flat(), strict=True)), Fraction(0)) / 2
    if c["theorem"] == "thm2":
        D = c["Delta"] - np.asarray(scenario.theorem2.Delta0, dtype=float)
        Dq = exact.rational_matrix(D.reshape(-1, 1))
        Z = exact.solve(c["Gamma"], D.reshape(-1, 1))
        V0 += sum((exact.as_fraction(a) * exact.as_fraction(b) for a, b in
                   zip(Dq.to_list_flat(), Z.to_list_flat(), strict=True)), Fraction(0)) / 2
    level = max(V0, Fraction(c["delta"]) / Fraction(c["lam"]))
    P_inv = exact.solve(c["P"], np.eye(4)).to_list()
    squared = [2 * level * exact.as_fraction(P_inv[i][i]) for i in range(4)]
    ratios = [math.sqrt(float(sq)) / float(b) for sq, b in zip(squared, S.x_box, strict=True)]
    worst = int(np.argmax(ratios))
    closes = all(sq <= Fraction(float(b)) ** 2 for sq, b in zip(squared, S.x_box, strict=True))
    if c["raw"].get("verdict") == NOT_CERTIFIABLE:
        # the file claims that no certificate of the theorem's form closes; this one must not
        if closes:
            return RecheckItem("closure", VIOLATED,
                               f"the file says '{NOT_CERTIFIABLE}', but {{V <= "
                               f"{float(level):.6g}}} lies inside the x-box (at most "
                               f"{ratios[worst]:.3g} of it, exact)")
        return RecheckItem("closure", PROVED,
                           f"does not close, as the file's verdict '{NOT_CERTIFIABLE}' says: "
                           f"{{V <= max(V(0), δ/λ) = {float(level):.6g}}} reaches "
                           f"{ratios[worst]:.3g} times the x-box along axis {worst} (exact); "
                           f"that no W, ε_N, γ closes rests on verify's LP proof "
                           f"(status.certifiability), which is not re-run here")
    if closes:
        return RecheckItem("closure", PROVED, f"{{V <= {float(level):.6g}}} reaches at most "
                                              f"{ratios[worst]:.3g} of the x-box (exact)")
    return RecheckItem("closure", INCONCLUSIVE,
                       f"{{V <= max(V(0), δ/λ) = {float(level):.6g}}} reaches {ratios[worst]:.3g}"
                       f" times the x-box along axis {worst} (exact), so the trajectory may "
                       f"leave S, where ε_N/η were established")


