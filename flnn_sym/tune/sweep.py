"""The search of ``flnn-sym tune``: the Pareto sweep over torque levels and the gain search.

:func:`_search` runs, per torque level, SciPy's COBYLA (:func:`_cobyla`) from the best design
so far, constrained by the peak torque (continuous and sampled) and the sampled loop's
deviation; with ``--search-gains`` it first runs the outer COBYLA over the gains
(:func:`_gain_search`), each gain pair an inner search warm-started by :func:`_carry`.
Every design is checked by the scenario's rules first (a design the scenario would refuse
is infeasible). :func:`_front_sample` picks the evaluated points' Pareto front.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.optimize import minimize

from ..design.lyapunov_design import solve_lyapunov
from ..scenario import Scenario, ScenarioError, state_matrices
from .designs import design_from_parameters
from .evaluation import SAMPLED_E_TOL, _Evaluator
from .parameters import (
    GAIN_RANGES,
    GAIN_SHARE,
    _bounds,
    _from_unit,
    _gains_of,
    _names,
    _paper_values,
    _Q_of,
    _round_gains,
    _to_unit,
)

__all__: list[str] = []


def _cobyla(objective, constraints, z0: np.ndarray, bounds, maxfun: int,
            rhobeg: float = 1.0) -> None:
    """SciPy's COBYLA on min objective(z) s.t. every constraint(z) >= 0 and the box."""
    cons = [{"type": "ineq", "fun": c} for c in constraints]
    for i, (lo, hi) in enumerate(bounds):
        cons.append({"type": "ineq", "fun": lambda z, i=i, lo=lo: z[i] - lo})
        cons.append({"type": "ineq", "fun": lambda z, i=i, hi=hi: hi - z[i]})
    minimize(objective, z0, method="COBYLA", constraints=cons,
             options={"maxiter": max(maxfun, len(z0) + 2), "rhobeg": rhobeg, "tol": 1e-3})


def _pair(values: dict) -> tuple[float, float]:
    return float(values["kp"]), float(values["kv"])


def _search(scenario: Scenario, theorem: str, *, budget: int, evaluator: _Evaluator,
            score, levels: tuple[float, ...], log, gain_pairs: int = 0
            ) -> tuple[list, list]:
    """The Pareto sweep: for each torque level, COBYLA from the best point so far; with
    ``gain_pairs`` > 0, first the search over the gains (:func:`_gain_search`) on
    :data:`GAIN_SHARE` of the budget.

    ``score(design, Q)`` returns the objective (smaller is better) and its details. Returns
    the evaluated points and, per level, the index of the best feasible one."""
    points: list[dict] = []
    paper_values = _paper_values(scenario, theorem)
    names = _names(theorem)

    def fixed_of(gains: tuple[float, float]) -> dict:
        fixed = {"kp": gains[0], "kv": gains[1]}
        if theorem == "thm2":
            fixed["lam_min_Q"] = paper_values["lam_min_Q"]
        return fixed

    def evaluate(z: np.ndarray, gains: tuple[float, float]) -> dict:
        key = (gains, tuple(np.round(np.asarray(z, dtype=float), 12)))
        if key in evaluator.cache:
            return evaluator.cache[key]
        values = _from_unit(theorem, np.asarray(z), fixed_of(gains))
        try:
            design, Q = design_from_parameters(scenario, values, theorem=theorem)
        except ScenarioError:
            # the scenario's rules (flnn_sym.scenario.check_lyapunov): a tuned.toml with
            # these gains and this Q would be refused, so the design is infeasible
            point = {"values": values, "objective": math.inf, "util": math.inf}
            evaluator.cache[key] = point
            points.append(point)
            return point
        objective, details = score(design, Q)
        point = {"values": values, "objective": objective, **details, "util": math.inf}
        if math.isfinite(objective) and evaluator.count < budget:
            runs = evaluator.runs(design)
            point["runs"] = runs
            if runs["ok"] and runs["replica_ok"]:
                dev = runs["replica_deviation"]
                point["util"] = max(evaluator.utilisation(runs["peak_all"]),
                                    evaluator.utilisation(runs["replica_peak"]))
                # the deviation limit enters as a utilisation too: dev/tol <= 1
                point["deviation_util"] = dev / SAMPLED_E_TOL if math.isfinite(dev) else 0.0
        elif evaluator.count >= budget:
            point["util"] = math.inf
        evaluator.cache[key] = point
        points.append(point)
        return point

    def search_level(z: np.ndarray, gains: tuple[float, float], level: float, count: int,
                     stage_one: float) -> None:
        """COBYLA at fixed gains within ``count`` evaluations: stage 1 on ``stage_one`` of
        them (Theorem 2), stage 2 restarted on the rest."""
        start_count = evaluator.count

        def objective(zz):
            p = evaluate(zz, gains)
            return math.log(p["objective"]) if math.isfinite(p["objective"]) and \
                p["objective"] > 0 else 50.0

        def constraint(zz):
            p = evaluate(zz, gains)
            return level - p["util"] if math.isfinite(p["util"]) else level - 3.0

        def deviation(zz):
            p = evaluate(zz, gains)
            d = p.get("deviation_util", math.inf)
            return 1.0 - d if math.isfinite(d) else -2.0

        if theorem == "thm2":
            # stage 1: the two dominant parameters, log Γ (the bound falls as 1/√Γ) and
            # log ν (the boundary layer of u_c: what keeps the sampled loop from
            # chattering), with κ₂ and κ₁ tied to their bound-optimal values; stage 2:
            # every parameter
            base = _from_unit(theorem, z, fixed_of(gains))
            lift = _stage_one(scenario, base)
            z1 = np.array([math.log(base["Gamma"]), math.log(base["nu"])])
            bounds1 = [_bounds(theorem)[names.index("Gamma")],
                       _bounds(theorem)[names.index("nu")]]
            _cobyla(lambda y: objective(lift(y)),
                    [lambda y: constraint(lift(y)), lambda y: deviation(lift(y))],
                    z1, bounds1, max(int(count * stage_one), 4), rhobeg=0.7)
            best = _best(points, level, gains)
            z = _to_unit(theorem, points[best]["values"]) if best is not None else z
        # stage 2, restarted from the best point while the budget lasts
        stop = start_count + count
        while evaluator.count < min(stop, budget) - len(z) - 2:
            before = evaluator.count
            _cobyla(objective, [constraint, deviation], z, _bounds(theorem),
                    stop - evaluator.count, rhobeg=0.3 if theorem == "thm2" else 0.7)
            best = _best(points, level, gains)
            z = _to_unit(theorem, points[best]["values"]) if best is not None else z
            if evaluator.count == before:
                break

    def violation(p: dict) -> float:
        return max(p["util"], p.get("deviation_util", math.inf))

    def pair_value(gains: tuple[float, float], per_pair: int) -> tuple[float, float]:
        """Stage 1 at a gain pair, warm-started from the best design so far carried over to
        the pair, or from the scenario's own design at the pair when that start breaks a
        limit or the scenario's rules; its best log bound (of the least-violating design
        when none is feasible, 50 when none ran) and its constraint margin (>= 0:
        feasible)."""
        if evaluator.count >= budget:
            return 50.0, -2.0                 # the budget is spent: no runs, no proof
        i = _best(points, 1.0)
        carried, start = points[i if i is not None else 0]["values"], None
        if _accepted(scenario, carried, gains):
            start = _to_unit(theorem, _carry(scenario, carried, gains))
            if violation(evaluate(start, gains)) > 1.0:
                start = None
        if start is None:
            if not _accepted(scenario, paper_values, gains):
                log(f"tune: gains kp = {gains[0]:g}, kv = {gains[1]:g}: refused by the "
                    f"scenario's Lyapunov rule")
                return 50.0, -2.0
            start = _to_unit(theorem, paper_values)
        search_level(start, gains, 1.0, per_pair, 1.0)
        ran = [p for p in points if _pair(p["values"]) == gains
               and math.isfinite(p["objective"]) and math.isfinite(violation(p))]
        if not ran:
            log(f"tune: gains kp = {gains[0]:g}, kv = {gains[1]:g}: no design ran")
            return 50.0, -2.0
        best = min(ran, key=lambda p: (max(violation(p), 1.0), p["objective"]))
        log(f"tune: gains kp = {gains[0]:g}, kv = {gains[1]:g}: objective "
            f"{best['objective']:.4g} at peak/tau_max {best['util']:.3f}"
            f"{'' if violation(best) <= 1.0 else ' (no feasible design)'} "
            f"({evaluator.count} evaluations, {time.perf_counter() - t_start:.0f} s)")
        return math.log(best["objective"]), 1.0 - violation(best)

    t_start = time.perf_counter()
    paper_gains = _pair(paper_values)
    z_paper = _to_unit(theorem, paper_values)
    paper = evaluate(z_paper, paper_gains)
    best_per_level = []
    z, gains = z_paper, paper_gains
    u0 = paper["util"] if math.isfinite(paper["util"]) else 1.0
    if gain_pairs:
        per_pair = max(int(budget * GAIN_SHARE) // gain_pairs, 4)
        _gain_search(_round_gains(*paper_gains), pairs=gain_pairs,
                     value=lambda g: pair_value(g, per_pair))
        i = _best(points, 1.0)
        if i is not None:
            z, gains = _to_unit(theorem, points[i]["values"]), _pair(points[i]["values"])
    if u0 >= 1.0:
        levels = (1.0,)                       # no headroom to sweep: the limit itself
    per_level = max((budget - evaluator.count) // len(levels), 1)
    for fraction in levels:
        level = u0 + (1.0 - u0) * fraction if u0 < 1.0 else 1.0
        if evaluator.count < budget:
            search_level(z, gains, level, per_level, 2 / 5)
        i = _best(points, level)
        if i is not None:
            best_per_level.append((level, i))
            z, gains = _to_unit(theorem, points[i]["values"]), _pair(points[i]["values"])
            log(f"tune: {theorem} level {level:.3f} tau_max: objective "
                f"{points[i]['objective']:.4g} at peak/tau_max {points[i]['util']:.3f}, "
                f"kp = {gains[0]:g}, kv = {gains[1]:g} ({evaluator.count} evaluations, "
                f"{time.perf_counter() - t_start:.0f} s)")
        else:
            log(f"tune: {theorem} level {level:.3f} tau_max: no feasible design found")
    return points, best_per_level


def _gain_search(start: tuple[float, float], *, pairs: int, value) -> None:
    """COBYLA over (log k_p, log k_v) within :data:`GAIN_RANGES`, on at most ``pairs``
    evaluations of ``value(gains) -> (objective, margin)`` (margin >= 0: a feasible design
    at the pair; a pair the scenario's Lyapunov rule refuses has none), at gains rounded by
    :func:`_round_gains` (each rounded pair evaluated once)."""
    seen: dict = {}

    def at(y: np.ndarray) -> tuple[float, float]:
        gains = _round_gains(math.exp(float(y[0])), math.exp(float(y[1])))
        if gains not in seen:
            seen[gains] = value(gains)
        return seen[gains]

    bounds = [(math.log(lo), math.log(hi)) for lo, hi in GAIN_RANGES.values()]
    _cobyla(lambda y: at(y)[0], [lambda y: at(y)[1]], np.log(np.array(start)), bounds, pairs,
            rhobeg=0.7)


def _accepted(scenario: Scenario, values: dict, gains: tuple[float, float]) -> bool:
    """Whether the scenario's rules accept ``gains`` with the Q of ``values``
    (:func:`~flnn_sym.tune.parameters._gains_of`)."""
    try:
        _gains_of(scenario, dict(values, kp=gains[0], kv=gains[1]))
    except ScenarioError:
        return False
    return True


def _carry(scenario: Scenario, values: dict, gains: tuple[float, float]) -> dict:
    """``values`` moved to ``gains``: ν, κ₁ times and Γ, F over α = λ_max(P')/λ_max(P),
    P' the Lyapunov matrix of the new gains at the same Q (the gauge of :data:`THM2_RANGES`,
    exact when P' = αP), as the warm start of the search at the new pair."""
    Q = _Q_of(values)
    old = solve_lyapunov(state_matrices(_gains_of(scenario, values))[0], Q)
    out = dict(values, kp=gains[0], kv=gains[1])
    new = solve_lyapunov(state_matrices(_gains_of(scenario, out))[0], Q)
    alpha = float(np.linalg.eigvalsh(new)[-1] / np.linalg.eigvalsh(old)[-1])
    out.update(nu=values["nu"] * alpha, kappa1=values["kappa1"] * alpha,
               Gamma=values["Gamma"] / alpha, F=values["F"] / alpha)
    return out


def _front_sample(points: list, count: int) -> list[int]:
    """Up to ``count`` designs of the non-dominated set of the evaluated points (proved bound
    against peak/tau_max, feasible in the replica), spread evenly along it."""
    ok = [i for i, p in enumerate(points) if math.isfinite(p["objective"])
          and p["util"] <= 1.0 and p.get("deviation_util", math.inf) <= 1.0]
    ok.sort(key=lambda i: (points[i]["util"], points[i]["objective"]))
    front, best = [], math.inf
    for i in ok:
        if points[i]["objective"] < best:
            front.append(i)
            best = points[i]["objective"]
    if len(front) <= count:
        return front
    picks = np.unique(np.round(np.linspace(0, len(front) - 1, count)).astype(int))
    return [front[j] for j in picks]


def _best(points: list, level: float, gains: tuple[float, float] | None = None) -> int | None:
    """Index of the feasible point (peak within ``level``, deviation within the limit) with
    the smallest objective, among those at ``gains`` (None: any)."""
    feasible = [i for i, p in enumerate(points) if p["util"] <= level
                and p.get("deviation_util", math.inf) <= 1.0 and math.isfinite(p["objective"])
                and (gains is None or _pair(p["values"]) == gains)]
    return min(feasible, key=lambda j: points[j]["objective"]) if feasible else None


def _stage_one(scenario: Scenario, base: dict):
    """(log Γ, log ν) → the full search coordinates, with κ₂ = λ_Q/P/Γ and
    κ₁ ≥ 1.01·λ_Q/P/F, where λ_Q/P = λ_min(Q)/λ_max(P): the values at which neither term of
    λ₂ = min{λ_min(Q)/λ_max(P), κ₁λ_min(F), κ₂λ_min(Γ)} falls below the first while δ₂'s
    ½κ₂‖Δ‖² is smallest."""
    A, _ = state_matrices(_gains_of(scenario, base))

    def lift(y: np.ndarray) -> np.ndarray:
        values = dict(base)
        values["Gamma"] = math.exp(float(y[0]))
        values["nu"] = math.exp(float(y[1]))
        Q = _Q_of(values)
        P = solve_lyapunov(A, Q)
        ratio = float(np.linalg.eigvalsh(Q)[0] / np.linalg.eigvalsh(P)[-1])
        values["kappa2"] = ratio / values["Gamma"]
        values["kappa1"] = max(values["kappa1"], 1.01 * ratio / values["F"])
        return _to_unit("thm2", values)

    return lift


