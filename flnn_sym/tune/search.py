"""Certified design: gains for which the theorem proves a small bound, within the limits of the arm.

``flnn-sym tune`` searches the parameters Theorems 1 and 2 leave free, subject to the
arm's torque limits (``[actuators] tau_max``) and the rate the controller will run at
(``[deployment] rate_hz``):

- **Theorem 2.** η of (23) is proved for every x and t and every arm of the uncertainty box
  (:func:`flnn_sym.certify.eta_bound.prove_eta`: the guarantee holds for whichever arm of the box is
  the real one) and depends only on the box, k_p, k_v, the trajectory and the disturbance,
  so for fixed
  gains the guaranteed limsup ‖x‖ ≤ √(2δ₂/(λ₂λ_min(P))) is a closed-form function of Q, F,
  κ₁, κ₂, Γ and ν (:func:`flnn_sym.certify.certificates.theorem2_numbers`), and its closure holds
  (η needs no box). :func:`tune` minimises it with SciPy's COBYLA (derivative-free,
  constrained) over :data:`THM2_RANGES`, subject to the peak |τ_i| of the continuous loop
  along the default run and a seeded Monte Carlo of initial errors, arms and disturbances
  (drawn from the scenario's ``[verify]`` ranges) staying within a torque level; sweeping
  the level traces the Pareto front. Each front design is then generated as C
  (:func:`flnn_sym.codegen.generate_library`), compiled, and its sampled loop run at
  several rates (the library's own example loop: zero-order hold, the library's step, an
  RK4 arm); the tuned design is the front design with the smallest proved bound whose
  continuous runs and whose sampled loop at ``rate_hz`` stay within ``tau_max`` and whose
  sampled tracking error stays within :data:`SAMPLED_E_TOL` of the continuous one.
- **Theorem 2 with the gains** (``search_gains``). k_p and k_v change A, hence P, and η (δ₂
  of (23) grows with ‖(k_p, k_v)‖), so η is proved again at every gain pair, rounded to
  :data:`GAIN_DIGITS` so that each pair is proved once. An outer COBYLA over (log k_p, log
  k_v) in :data:`GAIN_RANGES` (every design within the scenario's own Lyapunov rule,
  :func:`flnn_sym.scenario.check_lyapunov`) evaluates :data:`GAIN_PAIRS` pairs, each by an
  inner COBYLA over (Γ, ν) at the torque limit, warm-started from the best design so far
  carried over to the pair (by the gauge of :data:`THM2_RANGES`), together on
  :data:`GAIN_SHARE` of the budget; the Pareto sweep then runs from the best pair. Every
  design keeps its gains: its P, η, constants ``k`` (which carry k_p and k_v into the closed
  loop, the replica and the C library) and ``tuned.toml``'s ``[gains]``.
- **Theorem 1.** ε_N is only sampled, so no design gets a proved bound;
  :mod:`flnn_sym.certify.certifiability` proves a lower bound on the region any certificate of the
  theorem's form promises. Its residual bound b does not depend on the design, so it is
  computed once per box scale, and COBYLA searches Q, F, κ, ν (within ``tau_max``) for the
  design that comes closest to closing. The claim covers exactly the designs evaluated.

:func:`~flnn_sym.tune.result.write_tune` writes ``tuned.toml`` (the scenario with the tuned design),
``certificate.json`` (from :func:`flnn_sym.verify.verify` on it, independently),
``tune.json``, ``tune.md`` and ``figures/pareto.png``.

The modules of the search are listed in :mod:`flnn_sym.tune`.
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import replace

import numpy as np

from ..certify.certifiability import closure_lower_bound
from ..certify.certificates import theorem2_certificate, theorem2_numbers
from ..certify.closure import closure_extent, exact_level
from ..certify.eta_bound import prove_eta
from ..design.controller import controller_design
from ..progress import Progress, reports_to_log
from ..scenario import Gains, Scenario, state_matrix
from ..verify import verify
from ..verify.pipeline import residual_bounds
from .designs import design_from_parameters, tuned_scenario
from .evaluation import PEAK_DT, SAMPLED_E_TOL, _Evaluator, _sampled_loop
from .parameters import GAIN_PAIRS, GAIN_RANGES, _paper_values, _ranges
from .result import TuneResult
from .sweep import _front_sample, _search

__all__ = ["TuneError", "DEFAULT_BUDGET", "DEFAULT_MONTE_CARLO", "LEVELS", "FRONT_DESIGNS",
           "RATE_FACTORS", "tune", "bench_iteration"]


DEFAULT_BUDGET = 240
"""Default number of design evaluations of the optimiser (each: one batch of closed-loop
runs, the default run and the Monte Carlo runs)."""

DEFAULT_MONTE_CARLO = 8
"""Default number of Monte Carlo runs whose peak torque is constrained with the default run."""

LEVELS = (0.5, 1.0)
"""Torque levels of the Pareto sweep: the constraint peak/tau_max <= u₀ + (1 − u₀)·level,
with u₀ the scenario design's own peak/tau_max (the headroom it leaves, swept)."""

FRONT_DESIGNS = 5
"""Designs of the evaluated points' Pareto front (besides the best of each level) that are
generated as C and run at every rate, for the table and the figure."""

RATE_FACTORS = (0.5, 1.0, 2.0)
"""The sample rates of the sampled-loop check and of the Pareto figure, times ``rate_hz``."""


class TuneError(RuntimeError):
    """No design in the searched range meets the limits; names the limit that binds.

    Parameters
    ----------
    limit : str
        The binding limit, e.g. ``actuators.tau_max[0]``.
    message : str
        One line: the limit, its value and the best the search found.

    Notes
    -----
    ``flnn-sym tune`` prints it and exits 1.
    """

    def __init__(self, limit: str, message: str) -> None:
        self.limit = limit
        super().__init__(message)


def _thm2_bound(design, eta) -> tuple[float, dict]:
    """The guaranteed limsup ‖x‖ of Theorem 2 in floating point (the search's objective)."""
    A = state_matrix(design.kp, design.kv)
    Q = -(A.T @ design.P + design.P @ A)
    eq, ep = np.linalg.eigvalsh(Q), np.linalg.eigvalsh(design.P)
    ef, eg = np.linalg.eigvalsh(design.F), np.linalg.eigvalsh(design.Gamma)
    numbers = theorem2_numbers(
        lam_min_Q=float(eq[0]), lam_max_P=float(ep[-1]), lam_min_P=float(ep[0]),
        kappa1=design.kappa1, kappa2=design.kappa2, nu=design.nu,
        lam_max_F_inv=1 / float(ef[0]), lam_min_F_inv=1 / float(ef[-1]),
        lam_max_Gamma_inv=1 / float(eg[0]), lam_min_Gamma_inv=1 / float(eg[-1]),
        W_norm=0.0, Delta=np.array([*eta.eta, 0.0, design.c0]))
    return float(numbers["x_bound"]), numbers


def _thm2_score(eta_of):
    """The proved bound of a design, with the η of its own gains (``eta_of((kp, kv))``)."""
    def score(design, Q):
        bound, numbers = _thm2_bound(design, eta_of((design.kp, design.kv)))
        return bound, {"lam": numbers["lam"], "delta": numbers["delta"]}
    return score


def _eta_proofs(scenario: Scenario, log):
    """η of (23) proved once per gain pair: :func:`flnn_sym.certify.eta_bound.prove_eta` on the
    scenario with those gains (every arm of the box); returns ``eta_of((kp, kv))`` and the dict of
    proofs it fills."""
    proofs: dict = {}

    def eta_of(gains: tuple[float, float]):
        if gains not in proofs:
            t0 = time.perf_counter()
            at = replace(scenario, gains=Gains(kp=gains[0], kv=gains[1]))
            proofs[gains] = prove_eta(at, arms="box")
            log(f"tune: eta proved at kp = {gains[0]:g}, kv = {gains[1]:g}: "
                f"{', '.join(f'{v:.4g}' for v in proofs[gains].eta)} "
                f"({time.perf_counter() - t0:.1f} s)")
        return proofs[gains]

    return eta_of, proofs


def _binding(points: list, tau_max: np.ndarray, rate: float) -> TuneError:
    """The error naming the limit that binds for the least-violating design evaluated."""
    ok = [p for p in points if p.get("runs", {}).get("ok")]
    if not ok:
        return TuneError("actuators.tau_max", "tune: infeasible: no design of the searched "
                                              "range could be simulated to the end")

    def ratios(peak) -> list[float]:
        return [float(peak[i] / tau_max[i]) if math.isfinite(tau_max[i]) else 0.0
                for i in range(2)]

    def violations(p: dict) -> dict:
        runs = p["runs"]
        out = {f"continuous:{i}": r for i, r in enumerate(ratios(runs["peak_all"]))}
        out.update({f"sampled:{i}": r for i, r in enumerate(ratios(runs["replica_peak"]))})
        dev = runs["replica_deviation"]
        out["deviation"] = dev / SAMPLED_E_TOL if math.isfinite(dev) else 0.0
        if not runs["replica_ok"]:
            out["deviation"] = math.inf
        return out

    best = min(ok, key=lambda p: max(violations(p).values()))
    v = violations(best)
    key = max(v, key=v.get)
    runs = best["runs"]
    count = f"the {len(points)} designs evaluated"
    if key == "deviation":
        what = "diverges" if not runs["replica_ok"] else \
            f"leaves the continuous loop by {runs['replica_deviation']:.3g} rad > " \
            f"{SAMPLED_E_TOL:g} rad"
        return TuneError("deployment.rate_hz",
                         f"tune: infeasible: the binding limit is deployment.rate_hz = "
                         f"{rate:g} Hz: the sampled loop of the least-violating of {count} "
                         f"{what}")
    kind, j = key.split(":")
    j = int(j)
    peak = runs["peak_all"][j] if kind == "continuous" else runs["replica_peak"][j]
    where = "over the default and Monte Carlo runs" if kind == "continuous" else \
        f"in the sampled loop at {rate:g} Hz"
    return TuneError(f"actuators.tau_max[{j}]",
                     f"tune: infeasible: the binding limit is actuators.tau_max[{j}] = "
                     f"{tau_max[j]:g} N m (joint {j + 1}): the least-violating of {count} "
                     f"peaks at |tau_{j + 1}| = {peak:.4g} N m {where}")


def _rates(scenario: Scenario, factors: tuple[float, ...]) -> list[float]:
    base = scenario.deployment.rate_hz
    return sorted({float(f * base) for f in (*factors, 1.0)
                   if f * base * scenario.simulation.t_final <= 1e7 and f * base >= 1})


def _row(label: str, point: dict, *, sampled: dict | None, rate: float,
         tau_max: np.ndarray) -> dict:
    runs = point.get("runs", {})
    bound = point["objective"]
    observed = runs.get("observed_late", math.nan)
    main = (sampled or {}).get(f"{rate:g}", {})
    return {"design": label, "parameters": point["values"], "guaranteed_x_bound": bound,
            "observed_late_x": observed,
            "ratio": bound / observed if observed and math.isfinite(observed) else None,
            "peak_tau_default": [float(v) for v in runs.get("peak_default", [math.inf] * 2)],
            "peak_tau_continuous": [float(v) for v in runs.get("peak_all", [math.inf] * 2)],
            "utilisation_continuous": point["util"],
            "sampled": sampled or {},
            "peak_tau_sampled": main.get("peak"), "sampled_deviation": main.get("deviation"),
            "feasible": bool(point["util"] <= 1.0 and main
                             and main["utilisation"] <= 1.0
                             and main["deviation"] <= SAMPLED_E_TOL),
            "lam": point.get("lam"), "delta": point.get("delta"),
            "lowest_closure_ratio": point.get("lowest_closure_ratio"),
            "closure_impossible": point.get("closure_impossible")}


def _region_ratio(design, certificate, scenario: Scenario) -> float:
    """How far {V <= max(V(0), δ/λ)} of the default run reaches, in units of x_box."""
    x0 = np.array([*scenario.initial.e, *scenario.initial.de])
    level = max(exact_level(x0=x0, P=certificate.P, W_tilde0=certificate.W, F=certificate.F,
                            Delta_tilde0=certificate.Delta - np.array(
                                scenario.theorem2.Delta0), Gamma=certificate.Gamma,
                            delta=certificate.delta, lam=certificate.lam))
    return float(closure_extent(P=certificate.P, level=level,
                                x_box=np.array(scenario.verify.x_box))["ratio"])


@reports_to_log
def tune(*, scenario: Scenario, theorem: str = "thm2", budget: int = DEFAULT_BUDGET,
         monte_carlo: int = DEFAULT_MONTE_CARLO, seed: int = 0, verify_tuned: bool = True,
         levels: tuple[float, ...] = LEVELS, rate_factors: tuple[float, ...] = RATE_FACTORS,
         front_designs: int = FRONT_DESIGNS, search_gains: bool = False,
         gain_pairs: int = GAIN_PAIRS, log=print) -> TuneResult:
    """Search the free parameters of a theorem for the best proved design within the limits.

    Parameters
    ----------
    scenario : Scenario
        The arm, the gains, the limits (``actuators.tau_max``, ``deployment.rate_hz``).
    theorem : str
        ``thm2`` (minimise the proved guaranteed limsup ‖x‖) or ``thm1`` (the
        certifiability of the designs in the range).
    budget : int
        Design evaluations of the optimiser (each one batch of closed-loop runs).
    monte_carlo : int
        Monte Carlo runs constrained with the default run (seeded, from ``[verify]``).
    seed : int
        Root seed of the Monte Carlo draws.
    verify_tuned : bool
        Verify the tuned scenario with :func:`flnn_sym.verify.verify` (for
        ``certificate.json``).
    levels : tuple of float
        Torque levels of the Pareto sweep, fractions of ``tau_max`` (:data:`LEVELS`).
    rate_factors : tuple of float
        Sample rates of the sampled-loop check, times ``rate_hz`` (:data:`RATE_FACTORS`;
        ``rate_hz`` itself is always included).
    front_designs : int
        Designs of the evaluated points' Pareto front also run as C (:data:`FRONT_DESIGNS`).
    search_gains : bool
        Also search k_p and k_v (Theorem 2 only) in :data:`GAIN_RANGES`: COBYLA over the
        gains on :data:`GAIN_SHARE` of the budget, each pair an inner search over (Γ, ν)
        with η proved at that pair; then the sweep from the best pair.
    gain_pairs : int
        Gain pairs the gain search evaluates (:data:`GAIN_PAIRS`; at least 4).
    log : callable
        Receives progress lines, and the progress of the design search and of every proof
        (:mod:`flnn_sym.progress`).

    Returns
    -------
    TuneResult
        The front, the tuned scenario and its verification.

    Raises
    ------
    TuneError
        When no design meets the limits (the message names the binding one).
    ValueError
        When ``search_gains`` is asked for Theorem 1 (its residual bound b would have to be
        computed again at every gain pair), or ``gain_pairs`` < 4.

    Notes
    -----
    See the module docstring for the method; every number of the result is measured or
    proved on this scenario, nothing is extrapolated.
    """
    if search_gains and theorem != "thm2":
        raise ValueError("search_gains: the gains are searched for Theorem 2 only")
    if search_gains and gain_pairs < 4:
        raise ValueError(f"gain_pairs must be at least 4 (COBYLA in two variables), got "
                         f"{gain_pairs}")
    start = time.perf_counter()
    tau_max = np.array(scenario.actuators.tau_max)
    rate = scenario.deployment.rate_hz
    evaluator = _Evaluator(scenario=scenario, theorem=theorem, monte_carlo=monte_carlo,
                           seed=seed)
    if theorem == "thm2":
        eta_of, proofs = _eta_proofs(scenario, log)
        score = _thm2_score(eta_of)
        claim = None
    else:
        score, claim = _thm1_score(scenario, log)
    with Progress("tune: design search", log=log,
                  measure=f"of {budget} design evaluations") as progress:
        evaluator.on_run = lambda count: progress.update(count / budget)
        points, front = _search(scenario, theorem, budget=budget, evaluator=evaluator,
                                score=score, levels=tuple(levels), log=log,
                                gain_pairs=gain_pairs if search_gains else 0)
        evaluator.on_run = None
    if not front:
        error = _binding(points, tau_max, rate)
        if claim is not None:
            c = claim(points)
            log(f"tune: thm1 certifiability of the designs evaluated: {c}")
            error = TuneError(error.limit, f"{error}; Theorem 1: {c['not_certifiable']} of "
                                           f"the {c['designs_evaluated']} designs evaluated "
                                           f"are proved not certifiable at every box scale "
                                           f"(least region/box {c['lowest_ratio']:.3g})")
        raise error
    rates = _rates(scenario, tuple(rate_factors))
    chosen = sorted({i for _, i in front} | set(_front_sample(points, front_designs)),
                    key=lambda i: points[i]["objective"])

    def sampled_of(i: int) -> dict:
        design, _ = design_from_parameters(scenario, points[i]["values"], theorem=theorem)
        return _sampled_loop(scenario, design, theorem, rates, evaluator, log)

    paper_sampled = sampled_of(0)
    rows = [_row("paper", points[0], sampled=paper_sampled, rate=rate, tau_max=tau_max)]
    for n, i in enumerate(chosen):
        level = max((lv for lv, j in front if j == i), default=None)
        label = f"tuned {n + 1} (peak <= {level:.3f} tau_max)" if level is not None else \
            f"front {n + 1} (peak {points[i]['util']:.3f} tau_max)"
        rows.append(_row(label, points[i],
                         sampled=paper_sampled if i == 0 else sampled_of(i), rate=rate,
                         tau_max=tau_max))
    feasible = [r for r in rows if r["feasible"]]
    if not feasible:
        worst = rows[1] if len(rows) > 1 else rows[0]
        main = worst["sampled"].get(f"{rate:g}", {})
        if main and main["utilisation"] > 1:
            j = int(np.argmax(np.array(main["peak"]) / tau_max))
            raise TuneError(f"actuators.tau_max[{j}]",
                            f"tune: infeasible: the binding limit is actuators.tau_max[{j}] = "
                            f"{tau_max[j]:g} N m: the sampled loop at deployment.rate_hz = "
                            f"{rate:g} Hz peaks at {main['peak'][j]:.4g} N m for every front "
                            f"design")
        if main and main["deviation"] > SAMPLED_E_TOL:
            raise TuneError("deployment.rate_hz",
                            f"tune: infeasible: the binding limit is deployment.rate_hz = "
                            f"{rate:g} Hz: the sampled loop leaves the continuous one by "
                            f"{main['deviation']:.3g} rad > {SAMPLED_E_TOL:g} rad")
        raise _binding(points, tau_max, rate)
    best = min(feasible, key=lambda r: r["guaranteed_x_bound"]
               if theorem == "thm2" else r["lowest_closure_ratio"])
    tuned = tuned_scenario(scenario, best["parameters"], theorem=theorem)
    summary = {"theorem": theorem, "tau_max": [float(v) for v in tau_max],
               "rate_hz": rate, "rates": rates, "budget": budget,
               "evaluations": evaluator.count, "monte_carlo": monte_carlo, "seed": seed,
               "levels": list(levels), "sampled_e_tol": SAMPLED_E_TOL, "peak_dt": PEAK_DT,
               "searched_range": {k: list(v) for k, v in _ranges(theorem).items()}
               | ({k: list(v) for k, v in GAIN_RANGES.items()} if search_gains else {}),
               "optimiser": "scipy.optimize.minimize(method='COBYLA') per torque level, "
                            "warm-started, constraint peak|tau|/tau_max <= level"
                            + ("; first COBYLA over (log kp, log kv), each pair COBYLA "
                               "over (log Gamma, log nu) at level 1" if search_gains else ""),
               "search_gains": search_gains,
               "gain_pairs": gain_pairs if search_gains else 0,
               "gains": {"kp": tuned.gains.kp, "kv": tuned.gains.kv},
               "tuned": best["design"]}
    report = None
    if theorem == "thm2":
        design = controller_design(tuned)
        eta = eta_of((tuned.gains.kp, tuned.gains.kv))
        cert = theorem2_certificate(design=design, Q=tuned.matrix("theorem1.Q"), fit=eta,
                                    label="tuned")
        region = _region_ratio(design, cert, tuned)
        paper_row = rows[0]
        summary.update({
            "eta": [float(v) for v in eta.eta],
            "eta_proofs": [{"kp": g[0], "kv": g[1], "eta": [float(v) for v in e.eta]}
                           for g, e in proofs.items()],
            "certificate": {"lam": cert.lam, "delta": cert.delta, "x_bound": cert.x_bound,
                            "lam_min_P": cert.lam_min_P},
            "region_over_x_box": region,
            "goals": {
                "x_bound_le_1": bool(cert.x_bound <= 1.0),
                "closure_box_le_4": bool(region <= 4.0),
                "peak_le_tau_max_continuous": bool(best["utilisation_continuous"] <= 1.0),
                "peak_le_tau_max_sampled": bool(
                    best["sampled"][f"{rate:g}"]["utilisation"] <= 1.0),
                "ratio": best["ratio"], "paper_ratio": paper_row["ratio"]}})
    else:
        summary["certifiability"] = claim(points)
    if verify_tuned:
        log(f"tune: verifying {tuned.name} ({theorem}) independently")
        report = verify(scenario=tuned, controllers=(theorem,), tighten=False, workers=1,
                        log=log)
        summary["verify"] = {"exit_code": report.exit_code,
                             "summary": report.summary_lines()[-1]}
    summary["wall_s"] = time.perf_counter() - start
    return TuneResult(theorem=theorem, scenario=scenario, tuned=tuned, rows=rows,
                      summary=summary, certificate_report=report)


def _thm1_score(scenario: Scenario, log):
    """The closure lower bound of :mod:`flnn_sym.certify.certifiability` per design (b computed once
    per box scale: it does not depend on the design), and the claim over the designs."""
    base = controller_design(scenario)
    t0 = time.perf_counter()
    scales = residual_bounds(scenario, base)
    log(f"tune: thm1 residual lower bounds b = "
        f"{', '.join(f'{b.b:.4g}' for _, _, b in scales)} at box scales "
        f"{', '.join(f'{s:g}' for s, _, _ in scales)} ({time.perf_counter() - t0:.1f} s)")

    def score(design, Q):
        rows = [closure_lower_bound(bound, design=design, Q=Q, x_box=box)
                for _, box, bound in scales]
        lowest = min(r.ratio for r in rows)
        return lowest, {"lowest_closure_ratio": lowest,
                        "closure_impossible": all(r.closes_impossible for r in rows)}

    def claim(points: list) -> dict:
        evaluated = [p for p in points if p.get("closure_impossible") is not None]
        impossible = [p for p in evaluated if p["closure_impossible"]]
        return {"designs_evaluated": len(evaluated), "not_certifiable": len(impossible),
                "all_not_certifiable": len(impossible) == len(evaluated),
                "lowest_ratio": min((p["lowest_closure_ratio"] for p in evaluated),
                                    default=None),
                "b": [b.b for _, _, b in scales],
                "scales": [s for s, _, _ in scales],
                "covers": "exactly the designs evaluated (their parameters are in rows and "
                          "tune.json), each at every box scale; nothing is claimed between "
                          "them",
                "method": "flnn_sym.certify.certifiability: LP dual on samples of S re-evaluated "
                          "in "
                          "interval arithmetic (every W), closure lower bound over every "
                          "gamma (exact)"}

    return score, claim


def bench_iteration(*, scenario: Scenario, theorem: str = "thm2",
                    monte_carlo: int = DEFAULT_MONTE_CARLO, repeats: int = 3) -> dict:
    """Time one design evaluation of the search (``flnn-sym bench``'s ``tune_iteration``).

    Parameters
    ----------
    scenario : Scenario
        The scenario (the default one for the reported numbers).
    theorem : str
        ``thm2`` or ``thm1``.
    monte_carlo : int
        Monte Carlo runs of the batch (the search's default).
    repeats : int
        Repeats of each; the median is reported.

    Returns
    -------
    dict
        ``name, value, unit, baseline, baseline_value, ratio, runs, backend``, and
        ``same_peaks``: whether both evaluations found the same peak torques (to 1e-6
        relative).

    Notes
    -----
    One evaluation is what the optimiser pays per design: the batch of the default run and
    the Monte Carlo runs over the horizon and over the 1 ms early window, their torques and
    the sampled-loop replica at ``rate_hz``. The baseline is the same evaluation of the
    same design with the batch through CVODES (``backend="cvodes"``), in the same process;
    both are warmed up first.
    """
    design, _ = design_from_parameters(scenario, _paper_values(scenario, theorem),
                                       theorem=theorem)
    timings, peaks = {}, {}
    for backend in ("auto", "cvodes"):
        evaluator = _Evaluator(scenario=scenario, theorem=theorem, monte_carlo=monte_carlo,
                               seed=0, backend=backend)
        out = evaluator.runs(design)                 # warm-up: builds the integrators
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            out = evaluator.runs(design)
            times.append(time.perf_counter() - start)
        timings[backend] = statistics.median(times)
        peaks[backend] = np.asarray(out.get("peak_all", [math.nan, math.nan]), dtype=float)
    same = bool(np.allclose(peaks["auto"], peaks["cvodes"], rtol=1e-6, atol=0.0))
    return {"name": "tune_iteration", "value": timings["auto"], "unit": "s",
            "baseline": "the same design evaluation with the batch through CVODES",
            "baseline_value": timings["cvodes"], "ratio": timings["cvodes"] / timings["auto"],
            "runs": repeats, "batch_runs": 1 + monte_carlo, "same_peaks": same}
