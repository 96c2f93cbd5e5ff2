"""The search for a counterexample to a file's ε_N (Theorem 1) or η (Theorem 2).

‖f − Wᵀφ‖ − ε_N (‖f‖ − η(‖x‖)) is evaluated at scrambled Sobol points of S (seeded, not the
verifier's seeds) and at every corner of S, at every corner of the disturbance box, then
maximised locally (L-BFGS-B within the box) from the best of them and from the file's own
worst sample; a point whose interval enclosure (:mod:`flnn_sym.proof.tape`) lies wholly
above the claim violates it. When none is found the claim held on the points searched —
unless a prover (:mod:`flnn_sym.certify.recheck_proofs`) proves it.
"""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import mpmath
import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from ..design.controller import ControllerDesign
from ..proof.tape import interval_function
from ..scenario import PARAM_NAMES, Scenario
from ..verify.verdict import PROVED, SAMPLED, VIOLATED
from .recheck_file import _Set
from .recheck_proofs import PROVE_SECONDS, _global_eta, prove_eps_N, recheck_eta
from .recheck_results import RecheckItem, point_text
from .samples import model_error_function

__all__ = [
    "SEARCH_POINTS",
    "SEARCH_STARTS",
    "START_SEPARATION",
    "CORNER_TIMES",
    "SEARCH_SEED",
    "SEARCH_SCALES",
    "GLOBAL_SEARCH_SCALE",
    "TIME_SEARCH_FACTOR",
]

_iv = mpmath.iv

SEARCH_POINTS = 8192
"""Scrambled Sobol points of S per scale of :data:`SEARCH_SCALES` (each at every corner of
the disturbance box) in the search for a point above ε_N or η."""

SEARCH_STARTS = 24
"""Local maximisations (L-BFGS-B within S) started from the best points searched, each at
least :data:`START_SEPARATION` from the others (else they climb the same maximum)."""

START_SEPARATION = 0.05
"""Least distance between two starts, as a fraction of the width of S along some axis."""

CORNER_TIMES = 257
"""Times (uniform on [0, T]) at which every corner of the x-box × arm box is searched: the
largest residuals sit on the faces of S."""

SEARCH_SEED = 20011
"""Root seed of the search (other than the verifier's, so its points are new)."""

SEARCH_SCALES = (1.0, 0.25, 0.0625)
"""The x-box is searched at these scales: η(‖x‖) is smallest near x = 0."""


GLOBAL_SEARCH_SCALE = 20.0
"""How far beyond S's x-box the search for a counterexample to a global η looks."""


TIME_SEARCH_FACTOR = 100.0
"""A claim for every t >= 0 is searched on t in [0, TIME_SEARCH_FACTOR · T]: a disturbance
that is not periodic may exceed η only long after the simulated horizon."""


def _search_set(c: dict, scenario: Scenario, S: _Set) -> _Set:
    """The set the search for a counterexample covers: the certificate's S, with every x (a
    box :data:`GLOBAL_SEARCH_SCALE` times the scenario's x-box) for a global η, and times up
    to :data:`TIME_SEARCH_FACTOR` · T for a claim on every t >= 0."""
    t_final = S.t_final * TIME_SEARCH_FACTOR if S.every_t else S.t_final
    x_box = S.x_box * GLOBAL_SEARCH_SCALE if _global_eta(c["raw"]) is not None else S.x_box
    return replace(S, x_box=x_box, t_final=t_final)


def _excess_function(scenario: Scenario, S: _Set, c: dict) -> ca.Function:
    """z = (t, x, varying arm) ↦ ‖f − Wᵀφ‖ − ε_N (or ‖f‖ − η(‖x‖)) and its gradient."""
    fn = model_error_function(scenario.flnn, scenario.trajectory)
    varying = S.varying
    z = ca.SX.sym("z", 5 + varying.size)
    d = ca.SX.sym("d", 2)
    k = ca.SX.sym("k", fn.size1_in(4))
    p = ca.SX(ca.DM(S.lower))
    for j, i in enumerate(varying):
        p[int(i)] = z[5 + j]
    f, phi = fn(z[0], z[1:5], p, d, k)
    if c["theorem"] == "thm1":
        r = f - ca.DM(c["W"]).T @ phi
        excess = ca.norm_2(r) - c["eps_N"]
    else:
        x_norm = ca.norm_2(z[1:5])
        d1, d2, d3 = (float(v) for v in c["eta"])
        excess = ca.norm_2(f) - (d1 + d2 * x_norm + d3 * x_norm ** 2)
    return ca.Function("flnn_recheck_excess", [z, d, k], [excess, ca.gradient(excess, z)],
                       ["z", "d", "k"], ["excess", "grad"])


def _design_constants(c: dict, scenario: Scenario) -> np.ndarray:
    return ControllerDesign(
        kp=c["kp"], kv=c["kv"], P=c["P"], c0=c["c0"], m=c["m"], F=c["F"],
        kappa=c.get("kappa", c.get("kappa1")), nu=c["nu"],
        p0=scenario.robot_nominal.vector(), kappa1=c.get("kappa1", scenario.theorem2.kappa1),
        kappa2=c.get("kappa2", scenario.theorem2.kappa2),
        Gamma=c.get("Gamma", scenario.matrix("theorem2.Gamma")), flnn=scenario.flnn,
    ).constants()


def _bounds(S: _Set) -> tuple[np.ndarray, np.ndarray]:
    v = S.varying
    lo = np.concatenate([[0.0], -S.x_box, S.lower[v]])
    hi = np.concatenate([[S.t_final], S.x_box, S.upper[v]])
    return lo, hi


def _start_points(S: _Set, points: int) -> np.ndarray:
    lo, hi = _bounds(S)
    dim = lo.size
    out = []
    for level, scale in enumerate(SEARCH_SCALES):
        u = qmc.Sobol(d=dim, scramble=True, seed=SEARCH_SEED + level).random_base2(
            max(1, int(round(math.log2(max(points, 2))))))
        z = lo + (hi - lo) * u
        z[:, 1:5] *= scale
        out.append(z)
    return np.vstack(out)


def _argmax_point(c: dict, S: _Set) -> tuple[np.ndarray, np.ndarray] | None:
    arg = c.get("argmax")
    if not isinstance(arg, dict):
        return None
    try:
        arm = S.lower.copy()
        for name, value in dict(arg.get("arm", {})).items():
            arm[PARAM_NAMES.index(name)] = float(value)
        z = np.concatenate([[float(arg["t"])], [float(v) for v in arg["e"]],
                            [float(v) for v in arg["de"]], arm[S.varying]])
        d = np.array([float(v) for v in arg["d"]])
    except (KeyError, TypeError, ValueError):
        return None
    lo, hi = _bounds(S)
    return np.clip(z, lo, hi), d


def _describe(z: np.ndarray, d: np.ndarray, S: _Set) -> dict:
    return {"t": float(z[0]), "e": [float(v) for v in z[1:3]],
            "de": [float(v) for v in z[3:5]],
            "arm": {PARAM_NAMES[int(i)]: float(z[5 + j]) for j, i in enumerate(S.varying)},
            "d": [float(v) for v in d]}


def _enclosure(scenario: Scenario, S: _Set, c: dict, k: np.ndarray, z: np.ndarray,
               d: np.ndarray):
    """The residual (‖f − Wᵀφ‖ or ‖f‖) and its threshold at z, as intervals (the tape)."""
    tape = interval_function(model_error_function(scenario.flnn, scenario.trajectory))
    p = S.lower.copy()
    p[S.varying] = z[5:]
    f, phi = tape([z[0]], z[1:5], p, d, k)
    if c["theorem"] == "thm1":
        W = c["W"]
        r = [f[i] - sum((_iv.mpf(float(W[a, i])) * phi[a] for a in range(W.shape[0])),
                        _iv.mpf(0)) for i in range(2)]
        threshold = _iv.mpf(c["eps_N"])
    else:
        r = list(f)
        x_norm = _iv.sqrt(sum((_iv.mpf(float(v)) ** 2 for v in z[1:5]), _iv.mpf(0)))
        d1, d2, d3 = (_iv.mpf(float(v)) for v in c["eta"])
        threshold = d1 + d2 * x_norm + d3 * x_norm ** 2
    return _iv.sqrt(r[0] ** 2 + r[1] ** 2), threshold


def _corner_grid(S: _Set) -> np.ndarray:
    """Every corner of the x-box × the arm box at :data:`CORNER_TIMES` times of [0, T]."""
    signs = np.array(np.meshgrid(*[(-1.0, 1.0)] * 4, indexing="ij")).reshape(4, -1).T
    v = S.varying
    arms = (np.array(np.meshgrid(*[(S.lower[i], S.upper[i]) for i in v], indexing="ij"))
            .reshape(v.size, -1).T if v.size else np.zeros((1, 0)))
    return np.array([np.concatenate([[t], s * S.x_box, a])
                     for t in np.linspace(0.0, S.t_final, CORNER_TIMES)
                     for s in signs for a in arms])


def _diverse_starts(Z: np.ndarray, values: np.ndarray, corners: np.ndarray,
                    width: np.ndarray) -> list:
    """The best points, skipping any within :data:`START_SEPARATION` of a chosen one."""
    chosen: list = []
    for o in np.argsort(values, axis=None)[::-1]:
        ci, j = np.unravel_index(o, values.shape)
        if not np.isfinite(values[ci, j]):
            break
        if any(cj == ci and np.max(np.abs(Z[j] - z) / width) < START_SEPARATION
               for cj, z in ((c, z) for z, d, c in chosen)):
            continue
        chosen.append((Z[j].copy(), corners[ci], ci))
        if len(chosen) >= SEARCH_STARTS:
            break
    return [(z, d) for z, d, _ in chosen]


def _search_item(c: dict, scenario: Scenario, S: _Set, points: int, log: dict,
                 prove_seconds: float = PROVE_SECONDS,
                 proofs: dict | None = None, own: _Set | None = None) -> RecheckItem:
    """Violate ε_N (η) by a point of S above it, else ask the prover; else held on samples."""
    what = "eps_N" if c["theorem"] == "thm1" else "eta"
    fn = _excess_function(scenario, S, c)
    k = _design_constants(c, scenario)
    corners = S.corners()
    Z = np.vstack([_start_points(S, points), _corner_grid(S)])
    lo, hi = _bounds(S)
    mapped = fn.map(Z.shape[0], "serial")
    values = np.vstack([np.array(mapped(Z.T, np.tile(d.reshape(2, 1), (1, Z.shape[0])), k)[0]
                                 ).ravel() for d in corners])          # (C, K)
    values = np.where(np.isfinite(values), values, -np.inf)
    width = np.where(hi > lo, hi - lo, 1.0)
    starts = _diverse_starts(Z, values, corners, width)
    known = _argmax_point(c, S)
    if known is not None:
        starts.insert(0, known)
    top = np.unravel_index(int(np.argmax(values)), values.shape)
    candidates = [(float(values[top]), Z[top[1]], corners[top[0]])]
    for z0, d in starts:
        def objective(z, d=d):
            e, g = fn(z, d, k)
            e = float(e)
            if not math.isfinite(e):
                return 1e300, np.zeros_like(z)
            return -e, -np.array(g).ravel()

        res = minimize(objective, z0, jac=True, method="L-BFGS-B",
                       bounds=list(zip(lo, hi, strict=True)),
                       options={"maxiter": 200, "ftol": 1e-14, "gtol": 1e-10})
        z = np.clip(res.x, lo, hi)
        candidates.append((float(fn(z, d, k)[0]), z, d))
    candidates.sort(key=lambda item: -item[0])
    log[f"{c['theorem']}/{c['name']}"] = {"points": int(Z.shape[0]),
                                          "disturbance_corners": int(corners.shape[0]),
                                          "local_maximisations": len(starts),
                                          "best_excess": candidates[0][0]}
    claim = (f"eps_N = {c['eps_N']!r}" if what == "eps_N" else
             f"eta = ({', '.join(repr(float(v)) for v in c['eta'])})")
    for value, z, d in candidates[:4]:
        if value <= 0:
            break
        residual, threshold = _enclosure(scenario, S, c, k, z, d)
        excess = residual - threshold
        if excess.a > 0:
            point = _describe(z, d, S)
            point.update({"residual": float(residual.a), "threshold": float(threshold.b),
                          "residual_enclosure": [float(residual.a), float(residual.b)]})
            name = "‖f − Wᵀφ‖" if what == "eps_N" else "‖f‖"
            bound = "ε_N" if what == "eps_N" else "η(‖x‖)"
            return RecheckItem(what, VIOLATED,
                               f"{claim} is exceeded on S: {name} >= {float(residual.a):.8g} "
                               f"> {bound} = {float(threshold.b):.8g} (interval enclosure)",
                               counterexample=point)
    best_value, best_z, best_d = candidates[0]
    if what == "eps_N":
        # certificates that share W and ε_N (the spectral one shares the paper's) share the
        # branch and bound of this run of the check (``proofs``; no cache across runs)
        proofs = {} if proofs is None else proofs
        key = (np.asarray(c["W"], dtype=float).tobytes(), float(c["eps_N"]),
               S.lower.tobytes(), S.upper.tobytes())
        if key not in proofs:
            proofs[key] = prove_eps_N(c["raw"], scenario, own or S, seconds=prove_seconds)
        proof = proofs[key]
    else:
        proof = recheck_eta(c["raw"], scenario, own or S)
    if proof and proof.get("status") == VIOLATED:
        return RecheckItem(what, VIOLATED,
                           f"{claim} is exceeded on S: the branch and bound found ‖f − Wᵀφ‖ "
                           f"= {proof['value']:.8g} > ε_N (floating point at the point)",
                           counterexample=proof["point"])
    if proof and proof.get("status") == PROVED:
        return RecheckItem(what, PROVED, f"{claim}: {proof.get('method', 'proved')}")
    said = c["raw"].get("status", {}).get(what, {}).get("status")
    if what == "eps_N":
        why_not = ("the branch and bound did not reach it in its time limit" if prove_seconds > 0
                   else "no branch and bound was asked for: --prove-seconds 0")
    else:
        why_not = ("η is re-derived only when the file claims it for every x, and the "
                   "re-derived η must not exceed the claim and must cover S's time domain")
    return RecheckItem(what, SAMPLED,
                       f"{claim}: no point of S found above it ({Z.shape[0]} points × "
                       f"{corners.shape[0]} disturbance corners, {len(starts)} local "
                       f"maximisations; best margin {-best_value:.6g} at "
                       f"{point_text(_describe(best_z, best_d, S))}), but it is not proved "
                       f"between the points (the file says {said!r}; "
                       f"{why_not})")


