"""A proved η of (23), valid for every state, every time t ≥ 0 and every arm of the box.

Theorem 2 assumes ‖f(x)‖ ≤ η = δ₁ + δ₂‖x‖ + δ₃‖x‖² (23) on the region the trajectory visits.
This module proves such an η on **all** of x ∈ R⁴ (so the certificate needs no box and its
closure is automatic), for all t ≥ 0 where q_d and τ_d are periodic (else on [0, T]), and for
every arm of the uncertainty box (or for the true arm alone), from the structure of f of (5):

    f = M⁻¹[ΔM ζ + ΔC q̇ + ΔG − τ_d],   ΔM = M₀ − M, ΔC = C₀ − C, ΔG = G₀ − G,
    ζ = q̈_d − K x,  K = [k_p I, k_v I],  q̇ = q̇_d + ė.

With the derived model's structure (checked symbolically here): C q̇ = α₄ sin q₂ w(q̇),
w(v) = (−(2v₁v₂ + v₂²), v₁²), and ΔG = g(cos q₁ a(c) + sin q₁ sin q₂ b) with c = cos q₂,
a = (Δα₅ + Δα₆c, Δα₆c) and b = −Δα₆(1, 1):

    ‖M⁻¹ΔM ζ‖   ≤ A (‖q̈_d‖ + ‖K‖₂‖x‖),         A = sup ‖M⁻¹ΔM‖_F
    ‖M⁻¹ΔC q̇‖  ≤ B c_w (‖q̇_d‖ + ‖x‖)²,        B = sup |Δα₄ sin q₂| ‖M⁻¹‖_F, c_w = max ‖w(v)‖/‖v‖²
    ‖M⁻¹ΔG‖     ≤ Gr = g sup (‖M⁻¹a‖² + (1 − c²)‖M⁻¹b‖²)^½
    ‖M⁻¹τ_d‖    ≤ Σ_i D_i σ_i sup ‖M⁻¹e_i‖,     |d_i| ≤ D_i, |τ_d,i(t)| ≤ σ_i

so δ₁ = A·sup‖q̈_d‖ + Gr + Σ D_iσ_i sup‖M⁻¹e_i‖ + B c_w (sup‖q̇_d‖)², δ₂ = A‖K‖₂ + 2B c_w
sup‖q̇_d‖, δ₃ = B c_w. Every sup over (q₂, arm) is certified by the interval branch and bound
of :func:`flnn_sym.certify.inertia.certify_max`; every sup over t by an interval branch and bound on
one period of the expressions (:mod:`flnn_sym.proof.tape`), the period itself checked
symbolically; the combination is rounded upward.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from fractions import Fraction

import casadi as ca
import mpmath
import numpy as np
import sympy as sp

from ..caches import cached
from ..derivation.checks import prove_zero
from ..expressions import T
from ..model.paper import derived_model
from ..progress import Progress, announce
from ..proof.tape import interval_function
from ..scenario import PARAM_NAMES, Scenario
from ..trajectory import trajectory_expressions
from .inertia import BoundFunction, _even_in_c_form, certify_max

__all__ = ["EtaBound", "TimeSup", "prove_eta", "sup_over_time", "common_period", "sqrt_up",
           "arm_sups", "sups_key", "sups_entry"]

_iv = mpmath.iv
_C = sp.Symbol("c", real=True)
"""cos q₂."""

ETA_RTOL = 1e-2
"""Relative gap at which each branch and bound of this module stops."""


@dataclass(frozen=True)
class TimeSup:
    """A proved supremum over time of a non-negative function of t.

    Parameters
    ----------
    upper : float
        ≥ the supremum (outward-rounded interval arithmetic).
    lower : float
        ≤ the supremum (the largest value found).
    domain : str
        ``"t >= 0"`` (a checked period was searched) or ``"[0, T]"``.
    period : float or None
        The period searched, when there is one.
    cells : int
        Intervals evaluated.

    Notes
    -----
    ``upper`` is what the bound uses.
    """

    upper: float
    lower: float
    domain: str
    period: float | None
    cells: int

    def as_dict(self) -> dict:
        """Return the supremum as JSON data.

        Returns
        -------
        dict
            Every field.

        Notes
        -----
        ``lower`` is attained, so ``upper − lower`` is the gap.
        """
        return {"upper": self.upper, "lower": self.lower, "domain": self.domain,
                "period": self.period, "cells": self.cells}


@dataclass(frozen=True)
class EtaBound:
    """η = δ₁ + δ₂‖x‖ + δ₃‖x‖² of (23), proved for every x.

    Parameters
    ----------
    delta1, delta2, delta3 : float
        The coefficients, rounded up.
    arms : str
        ``"box"`` (every arm of the uncertainty box) or ``"true"`` (the true arm only).
    domain : str
        ``"t >= 0"`` when every time function is periodic (checked), else ``"[0, T]"``.
    terms : dict
        Each certified supremum: its upper bound and the value found (how tight it is).

    Notes
    -----
    Holds for all x ∈ R⁴, so a Theorem 2 certificate built on it needs no box of S.
    """

    delta1: float
    delta2: float
    delta3: float
    arms: str
    domain: str
    terms: dict

    @property
    def eta(self) -> np.ndarray:
        """(3,) ndarray : (δ₁, δ₂, δ₃)."""
        return np.array([self.delta1, self.delta2, self.delta3])

    def summary(self) -> dict:
        """The bound as the ``fit`` entry of a Theorem 2 certificate.

        Returns
        -------
        dict
            :meth:`as_dict`.

        Notes
        -----
        Lets :func:`flnn_sym.certify.certificates.theorem2_certificate` take a proved η in place of
        a fitted one.
        """
        return self.as_dict()

    def as_dict(self) -> dict:
        """Return the bound as JSON data.

        Returns
        -------
        dict
            ``eta``, ``arms``, ``domain``, ``terms``, ``status`` and ``method``.

        Notes
        -----
        ``terms`` shows how tight each supremum is (upper bound against the value found).
        """
        return {"eta": [float(v) for v in self.eta], "arms": self.arms, "domain": self.domain,
                "terms": self.terms, "status": "proved",
                "method": "structural bound of f over all x; suprema over (q2, arm) by "
                          "interval branch and bound, over t by interval branch and bound "
                          "on a symbolically checked period; rounded up"}


# --------------------------------------------------------------------------- time
def common_period(exprs) -> sp.Expr | None:
    """A common period of SymPy functions of t, checked symbolically, or None.

    Parameters
    ----------
    exprs : iterable of sympy.Expr
        Functions of :data:`flnn_sym.expressions.T`.

    Returns
    -------
    sympy.Expr or None
        P > 0 with e(t + P) = e(t) for every e (proved by
        :func:`flnn_sym.derivation.checks.prove_zero`),
        or None when some e is not periodic or the periods are incommensurable. A constant
        has every period; if all are constant the period is 1.

    Notes
    -----
    SymPy's ``periodicity`` proposes the period; it is accepted only when the identity
    e(t + P) − e(t) = 0 is proved.
    """
    periods = []
    for e in exprs:
        e = sp.sympify(e)
        if T not in e.free_symbols:
            continue
        try:
            p = sp.periodicity(e, T)
        except (NotImplementedError, ValueError, TypeError):
            return None
        if p is None or p == 0:
            return None
        periods.append(sp.nsimplify(p))
    if not periods:
        return sp.S.One
    period = periods[0]
    for p in periods[1:]:
        ratio = sp.nsimplify(period / p)
        if not ratio.is_rational:
            return None
        _, denominator = sp.fraction(ratio)     # period/p = n/m: the lcm is period·m = p·n
        period = period * denominator
    for e in exprs:
        if not prove_zero(sp.sympify(e).subs(T, T + period) - sp.sympify(e)):
            return None
    return period


def _sup_cells(F, lo: float, hi: float, *, rtol: float, max_cells: int) -> tuple[float, float,
                                                                                int]:
    """Interval branch and bound of sup F(t) over [lo, hi]: (upper, lower, cells)."""
    def upper(a: float, b: float) -> float:
        return float(F([_iv.mpf([a, b])])[0][0].b)

    def value(t: float) -> float:
        return float(F([t])[0][0].a)

    best = max(value(lo), value(hi), value(0.5 * (lo + hi)))
    heap = [(-upper(lo, hi), lo, hi)]
    cells = 1
    while True:
        top, a, b = heap[0]
        top = -top
        if top - best <= rtol * max(1.0, abs(best)) or cells >= max_cells:
            return top, best, cells
        heapq.heappop(heap)
        mid = 0.5 * (a + b)
        best = max(best, value(mid))
        for c, d in ((a, mid), (mid, b)):
            heapq.heappush(heap, (-upper(c, d), c, d))
            cells += 1


def sup_over_time(expr: sp.Expr, *, t_final: float, rtol: float = ETA_RTOL,
                  max_cells: int = 20000, period_of=None) -> TimeSup:
    """Prove an upper bound of sup_t expr(t) (for t ≥ 0 when periodic, else on [0, t_final]).

    Parameters
    ----------
    expr : sympy.Expr
        A function of t.
    t_final : float
        The horizon used when there is no period. [s]
    rtol : float
        Relative gap at which the branch and bound stops.
    max_cells : int
        Budget of intervals.
    period_of : iterable of sympy.Expr or None
        The expressions whose common period is searched (default: ``expr`` alone).

    Returns
    -------
    TimeSup
        The bound, the best value found, the domain covered.

    Notes
    -----
    With a checked period P the supremum over [0, P] is the supremum over all t ≥ 0.
    """
    from ..expressions import to_casadi

    period = common_period([expr] if period_of is None else list(period_of))
    t = ca.SX.sym("t")
    F = interval_function(ca.Function("flnn_sup", [t], [to_casadi(sp.sympify(expr), {T: t})]))
    if period is None:
        top, best, cells = _sup_cells(F, 0.0, float(t_final), rtol=rtol, max_cells=max_cells)
        return TimeSup(upper=top, lower=best, domain="[0, T]", period=None, cells=cells)
    end = math.nextafter(float(period), math.inf)
    top, best, cells = _sup_cells(F, 0.0, end, rtol=rtol, max_cells=max_cells)
    return TimeSup(upper=top, lower=best, domain="t >= 0", period=float(period), cells=cells)


# --------------------------------------------------------------------------- arm and q
def _structure(sym, dyn):
    """α₄, α₅ g, α₆ g of the derived model, with the structure of C and G checked."""
    q1, q2 = sym.q
    dq1, dq2 = sym.dq
    alpha4 = sp.simplify(-dyn.C[0, 0] / (sp.sin(q2) * dq2))
    w = sp.Matrix([-(2 * dq1 * dq2 + dq2**2), dq1**2])
    if not prove_zero(dyn.C * sym.dq - alpha4 * sp.sin(q2) * w):
        raise ArithmeticError("C q̇ is not α₄ sin q₂ w(q̇) for the derived model")
    g6 = sp.simplify(dyn.G[1] / sp.cos(q1 + q2))
    g5 = sp.simplify((dyn.G[0] - dyn.G[1]) / sp.cos(q1))
    if not prove_zero(dyn.G - sp.Matrix([g5 * sp.cos(q1) + g6 * sp.cos(q1 + q2),
                                         g6 * sp.cos(q1 + q2)])):
        raise ArithmeticError("G is not g(α₅ cos q₁ + α₆ cos(q₁ + q₂), α₆ cos(q₁ + q₂))")
    for e in (alpha4, g5, g6):
        if e.free_symbols & {q1, q2, dq1, dq2}:
            raise ArithmeticError("a coefficient of C or G depends on the state")
    return alpha4, g5, g6


def _arm_functions(nominal: dict, fixed: dict) -> tuple[dict, tuple]:
    """The squared suprema of the bound as rational functions of (c, varying parameters)."""
    sym, dyn = derived_model()
    q2 = sym.q[1]
    alpha4, g5, g6 = _structure(sym, dyn)
    nominal_values = {sym.param(n): sp.Rational(v) for n, v in nominal.items()}
    values = {sym.param(n): sp.Rational(v) for n, v in fixed.items()}

    def true(e):
        return sp.expand(sp.sympify(e).subs(sp.cos(q2), _C).subs(values))

    def nom(e):
        return sp.expand(sp.sympify(e).subs(sp.cos(q2), _C).subs(nominal_values))

    M = dyn.M.applyfunc(true)
    M0 = dyn.M.applyfunc(nom)
    # det with non-negative coefficients in (1 − c²): no cancellation in interval evaluation
    det = _even_in_c_form(sp.expand(M[0, 0] * M[1, 1] - M[0, 1] ** 2))
    adj = sp.Matrix([[M[1, 1], -M[0, 1]], [-M[1, 0], M[0, 0]]])

    def frob_sq(mat):
        """Sum of squares of the entries, each kept in product form (not expanded)."""
        return sp.Add(*[v ** 2 for v in mat], evaluate=False)

    d4, d5, d6 = (nom(e) - true(e) for e in (alpha4, g5, g6))
    a_vec = sp.Matrix([d5 + d6 * _C, d6 * _C])
    b_vec = sp.Matrix([-d6, -d6])
    exprs = {
        "A_sq": frob_sq(adj * (M0 - M)) / det**2,
        "B_sq": d4**2 * (1 - _C**2) * frob_sq(adj) / det**2,
        "Gr_sq": (frob_sq(adj * a_vec) + (1 - _C**2) * frob_sq(adj * b_vec)) / det**2,
        "col1_sq": frob_sq(adj[:, 0]) / det**2,
        "col2_sq": frob_sq(adj[:, 1]) / det**2,
    }
    variables = (_C, *(sym.param(n) for n in PARAM_NAMES if n not in fixed))
    out = {}
    for name, expr in exprs.items():
        gradient = tuple(sp.diff(expr, v) for v in variables)
        out[name] = BoundFunction(name=name, expr=expr, gradient=gradient, variables=variables)
    return out, variables


def _c_w(rtol: float) -> tuple[float, float]:
    """max over the unit circle of ‖w(v)‖, w(v) = (−(2v₁v₂ + v₂²), v₁²): (upper, found)."""
    th = ca.SX.sym("th")
    v1, v2 = ca.cos(th), ca.sin(th)
    F = interval_function(ca.Function("flnn_cw", [th],
                                      [ca.sqrt((2 * v1 * v2 + v2**2) ** 2 + v1**4)]))
    top, best, _ = _sup_cells(F, 0.0, math.nextafter(2 * math.pi, math.inf), rtol=rtol,
                              max_cells=20000)
    return top, best


def _up(value) -> float:
    return math.nextafter(float(value), math.inf)


def sqrt_up(value: float) -> float:
    """An upper bound of √value, exactly checked: the float r with r² >= value (exact).

    Parameters
    ----------
    value : float
        A non-negative float.

    Returns
    -------
    float
        The correctly rounded root, moved up one ulp when its exact square is below value.

    Notes
    -----
    ``math.sqrt`` rounds to nearest, so it lands below the exact root about half the time;
    an upper bound needs the check.
    """
    value = float(value)
    if value <= 0:
        return 0.0
    r = math.sqrt(value)
    while Fraction(r) ** 2 < Fraction(value):
        r = _up(r)
    return r


def prove_eta(scenario: Scenario, *, arms: str = "box", rtol: float = ETA_RTOL,
              max_boxes: int = 20_000) -> EtaBound:
    """Prove η of (23) for every x, every t (≥ 0 when periodic) and every arm (cached).

    Parameters
    ----------
    scenario : Scenario
        The arm box (or the true arm), the nominal arm, the gains, q_d, τ_d and the
        disturbance range.
    arms : str
        ``"box"`` for every arm of the uncertainty box, ``"true"`` for the true arm.
    rtol : float
        Relative gap of each branch and bound.
    max_boxes : int
        Budget of each branch and bound over (q₂, arm); a search that runs out of it is still
        sound, only looser (its ``converged`` is False in ``terms``).

    Returns
    -------
    EtaBound
        δ₁, δ₂, δ₃ (rounded up) with every supremum they are built from.

    Notes
    -----
    Cached per process by the scenario sections it depends on; see :func:`_prove_eta`.
    """
    if arms not in ("box", "true"):
        raise ValueError(f"arms must be 'box' or 'true', got {arms!r}")
    return _prove_eta_cached(scenario.robot_true, scenario.robot_nominal, scenario.uncertainty,
                             scenario.gains, scenario.trajectory, scenario.verify.disturbance,
                             scenario.simulation.t_final, arms, rtol, max_boxes)


@cached(maxsize=8)
def _prove_eta_cached(robot_true, robot_nominal, uncertainty, gains, trajectory, disturbance,
                      t_final, arms, rtol, max_boxes) -> EtaBound:
    from types import SimpleNamespace

    view = SimpleNamespace(robot_true=robot_true, robot_nominal=robot_nominal,
                           uncertainty=uncertainty, gains=gains, trajectory=trajectory,
                           verify=SimpleNamespace(disturbance=disturbance),
                           simulation=SimpleNamespace(t_final=t_final))
    return _prove_eta(view, arms=arms, rtol=rtol, max_boxes=max_boxes, store=True)


SUPS_FORMAT = "flnn_sym-arm-sups/1"
"""The ``format`` field of a stored set of suprema over (q₂, arm)."""

_KEYED_MODULES = ("certify.eta_bound", "certify.inertia", "model.paper", "derivation.checks",
                  "expressions")
"""The modules the suprema over (q₂, arm) depend on: their source is part of the key."""


def sups_key(nominal, lo, hi, *, rtol: float, max_boxes: int) -> str:
    """The digest of everything the suprema over (q₂, arm) of η's proof depend on.

    Parameters
    ----------
    nominal : array_like
        The nominal arm, in :data:`~flnn_sym.scenario.PARAM_NAMES` order.
    lo, hi : array_like
        The arm set (a point when equal).
    rtol, max_boxes : float, int
        The branch and bounds' gap and budget.

    Returns
    -------
    str
        SHA-256 (hex) of those inputs and of the source of the modules the proof runs.

    Notes
    -----
    The suprema do not depend on the gains, q_d or τ_d, so every scenario with the same arms
    (a tuner's gain pairs, an edited reference) shares them.
    """
    import hashlib
    import importlib
    from pathlib import Path

    data = [[float(v) for v in nominal], [float(v) for v in lo], [float(v) for v in hi],
            repr(float(rtol)), int(max_boxes)]
    digest = hashlib.sha256(repr(data).encode())
    for name in _KEYED_MODULES:
        module = importlib.import_module(f"flnn_sym.{name}")
        digest.update(Path(module.__file__).read_bytes())
    return digest.hexdigest()


def _stored_sups(key: str) -> dict | None:
    """Stored suprema for ``key`` whose seal holds (shipped or cached), else None."""
    from ..proof.store import stored_entries

    for _, entry in stored_entries(f"sups-{key[:32]}.json"):
        try:
            if entry.get("format") != SUPS_FORMAT or entry.get("key") != key:
                continue
            sups = {name: (float(v[0]), float(v[1]), bool(v[2]))
                    for name, v in entry["sups"].items()}
            if set(sups) != {"A", "B", "Gr", "col1", "col2"} or not all(
                    math.isfinite(v[0]) and v[0] >= 0 for v in sups.values()):
                continue
            return sups
        except (KeyError, TypeError, ValueError, IndexError):
            continue
    return None


def sups_entry(key: str, sups: dict) -> dict:
    """The stored form of the suprema of :func:`arm_sups`.

    Parameters
    ----------
    key : str
        :func:`sups_key`.
    sups : dict
        :func:`arm_sups`'s suprema, by name.

    Returns
    -------
    dict
        ``format``, ``key`` and the suprema as lists.

    Notes
    -----
    Written to the user's sealed cache, or shipped by ``python tools/ship.py eta``.
    """
    return {"format": SUPS_FORMAT, "key": key,
            "sups": {name: list(v) for name, v in sups.items()}}


def arm_sups(nominal: np.ndarray, lo: np.ndarray, hi: np.ndarray, *, rtol: float,
             max_boxes: int, store: bool = False) -> dict:
    """The proved suprema over (q₂, arm) that η of (23) is built from.

    Parameters
    ----------
    nominal : (8,) ndarray
        The nominal arm.
    lo, hi : (8,) ndarray
        The arm set (the uncertainty box, or the true arm as a point).
    rtol, max_boxes : float, int
        Gap and budget of each interval branch and bound.
    store : bool
        Read and write the sealed proof store (:mod:`flnn_sym.proof.store`); False proves
        from scratch.

    Returns
    -------
    dict
        ``A, B, Gr, col1, col2`` → (upper bound, value found, converged).

    Notes
    -----
    Each upper bound is the square root, rounded up and checked exactly, of an interval
    branch and bound's certified maximum (:func:`flnn_sym.certify.inertia.certify_max`). A search
    over a box of arms is announced up front, and the progress of the five searches goes
    to :func:`flnn_sym.progress.current_log`.
    """
    key = sups_key(nominal, lo, hi, rtol=rtol, max_boxes=max_boxes) if store else ""
    if store:
        stored = _stored_sups(key)
        if stored is not None:
            return stored
    names = dict(zip(PARAM_NAMES, nominal, strict=True))
    fixed = {n: float(lo[i]) for i, n in enumerate(PARAM_NAMES) if lo[i] == hi[i]}
    varying = [i for i, n in enumerate(PARAM_NAMES) if n not in fixed]
    arms = "every arm of the uncertainty box" if varying else "the true arm"
    if varying:
        from ..proof.store import store_text

        what = ("η: no stored proof of its suprema over (q2, arm) for this arm box; proving "
                "them" if store else "η: proving its suprema over (q2, arm) from scratch")
        announce(f"{what} for {arms} by five interval branch and bounds (minutes: at most "
                 f"{max_boxes} boxes each). "
                 + (store_text("This proof") + " (the default scenario's ship with flnn_sym)"
                    if store else "Nothing stored is read, nothing is stored"))
    functions, _ = _arm_functions(names, fixed)
    lower = np.concatenate([[-1.0], np.asarray(lo, dtype=float)[varying]])
    upper = np.concatenate([[1.0], np.asarray(hi, dtype=float)[varying]])
    sups = {}
    with Progress(f"η suprema over (q2, arm), {arms}", measure="of the boxes resolved") \
            as progress:
        for i, (name, fn) in enumerate(functions.items()):
            ext = certify_max(fn, lower, upper, rtol=rtol, max_boxes=max_boxes,
                              progress=progress.part(i, len(functions)))
            sups[name[:-3]] = (sqrt_up(ext.certified) if ext.certified > 0 else 0.0,
                               math.sqrt(max(ext.sampled, 0.0)), bool(ext.converged))
    if store:
        from ..proof.store import store_entry

        store_entry(sups_entry(key, sups), f"sups-{key[:32]}.json")
    return sups


def _prove_eta(scenario, *, arms: str, rtol: float, max_boxes: int,
               store: bool = False) -> EtaBound:
    """The work of :func:`prove_eta` (see the module docstring for the inequalities); with
    ``store`` the suprema over (q₂, arm) come from the sealed proof store when present."""
    nominal = np.asarray(scenario.robot_nominal.vector(), dtype=float)
    if arms == "box":
        lo, hi = scenario.uncertainty.lower(), scenario.uncertainty.upper()
    else:
        lo = hi = np.asarray(scenario.robot_true.vector(), dtype=float)
    sups = arm_sups(nominal, np.asarray(lo, dtype=float), np.asarray(hi, dtype=float),
                    rtol=rtol, max_boxes=max_boxes, store=store)
    ex = trajectory_expressions(scenario.trajectory)
    Tf = scenario.simulation.t_final
    speed = sup_over_time(sp.sqrt(ex.dq_d[0] ** 2 + ex.dq_d[1] ** 2), t_final=Tf, rtol=rtol,
                          period_of=list(ex.dq_d))
    accel = sup_over_time(sp.sqrt(ex.ddq_d[0] ** 2 + ex.ddq_d[1] ** 2), t_final=Tf, rtol=rtol,
                          period_of=list(ex.ddq_d))
    sigma = [sup_over_time(sp.Abs(ex.tau_d[i]), t_final=Tf, rtol=rtol, period_of=[ex.tau_d[i]])
             for i in range(2)]
    D = [max(abs(iv.lo), abs(iv.hi)) for iv in scenario.verify.disturbance]
    cw_up, cw_found = _c_w(rtol)
    kp, kv = scenario.gains.kp, scenario.gains.kv
    K_sq = Fraction(kp) ** 2 + Fraction(kv) ** 2
    K = math.sqrt(float(K_sq))
    while Fraction(K) ** 2 < K_sq:
        K = _up(K)
    iv = _iv.mpf
    A, B, Gr = iv(sups["A"][0]), iv(sups["B"][0]), iv(sups["Gr"][0])
    cw, vd, ad = iv(cw_up), iv(speed.upper), iv(accel.upper)
    dist = iv(D[0]) * iv(sigma[0].upper) * iv(sups["col1"][0]) \
        + iv(D[1]) * iv(sigma[1].upper) * iv(sups["col2"][0])
    delta1 = A * ad + Gr + dist + B * cw * vd**2
    delta2 = A * iv(K) + 2 * B * cw * vd
    delta3 = B * cw
    domain = "t >= 0" if all(s.domain == "t >= 0" for s in (speed, accel, *sigma)) \
        else "[0, T]"
    terms = {name: {"upper": v[0], "found": v[1], "converged": v[2]}
             for name, v in sups.items()}
    terms.update({"c_w": {"upper": cw_up, "found": cw_found}, "K_norm": K,
                  "sup_dq_d": speed.as_dict(), "sup_ddq_d": accel.as_dict(),
                  "sup_tau_d": [s.as_dict() for s in sigma], "D": D})
    return EtaBound(delta1=float(delta1.b), delta2=float(delta2.b), delta3=float(delta3.b),
                    arms=arms, domain=domain, terms=terms)
