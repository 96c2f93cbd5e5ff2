"""The verification pipeline: simulate, build S and the certificates (tightened), check.

:func:`verify` runs every controller asked for; each goes through
:func:`_verify_controller`: the default run (and the Monte Carlo runs) are simulated; the
certificates of (18) are fitted on samples of S (and tightened: γ, then Q; for Theorem 1 also
the sharper ``spectral`` analysis and the ``true arm`` reading), Theorem 1's ε_N is proved on
all of S by branch and bound (:func:`proved_eps`; stored proofs are reused), Theorem 2's η for
every x and t (:mod:`flnn_sym.certify.eta_bound`); every check of the registry runs on the default
run
of each design and on every Monte Carlo run. Theorem 1's W is fitted on samples no run
contributed to, so the checks of ε along the runs use held-out states.

With two or more workers and no Monte Carlo, the parts that need nothing from Theorem 1's
chain of fits (the residual bounds of its certifiability scan, its ``true arm`` certificate
and Theorem 2's whole verification) are computed by a second process
(:mod:`flnn_sym.verify.parallel`) meanwhile: the same functions on the same values, so the
report is the one a serial run (``workers=1``) writes.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import time
from dataclasses import dataclass, replace
from types import SimpleNamespace

import numpy as np
from scipy.optimize import minimize_scalar

from ..caches import cached
from ..certify.certifiability import closure_lower_bound, model_evaluator, residual_lower_bound
from ..certify.certificates import (
    Theorem1Certificate,
    theorem1_certificate,
    theorem1_numbers,
    theorem2_certificate,
)
from ..certify.eta_bound import prove_eta
from ..certify.fits import fit_ideal_weights, pareto_front
from ..certify.samples import SampleSet, join_runs, sample_set
from ..certify.tightening import optimise_gamma, optimise_Q
from ..certify.worst_case import cover_samples, fit_with_search
from ..design.controller import ControllerDesign, controller_design
from ..design.theorem import THEOREMS, Theorem
from ..progress import Progress, reports_to_log
from ..proof import proof_set
from ..proof.libm import libm_check
from ..proof.store import proved_eps_N
from ..scenario import PARAM_NAMES, ParamRange, Scenario, ScenarioError, UncertaintyBox
from ..simulation.closed_loop import ClosedLoop
from .cache import Keyed, digest
from .chain import chain_function
from .faults import FAULTS, fault_certificate, fault_design
from .montecarlo import (
    MonteCarloContext,
    MonteCarloSummary,
    Runner,
    check_scheduler,
    check_task,
    draw_runs,
    simulate_task,
)
from .parallel import SecondProcess
from .registry import run_checks, static_checks
from .results import CertificateVerification, ControllerVerification, VerifyReport
from .runs import RunData, RunSpec, closed_loop, default_spec, integrate, x_of
from .scope import arm_in_scope, scope_of

__all__ = ["verify", "base_samples"]


def base_samples(scenario: Scenario, design: ControllerDesign) -> SampleSet:
    """The samples of S before any run is joined (cached).

    Parameters
    ----------
    scenario : Scenario
        The ``[verify]`` section, the uncertainty box, the network and the trajectory.
    design : ControllerDesign
        The controller (only k_p, k_v and the nominal arm matter).

    Returns
    -------
    SampleSet
        :func:`flnn_sym.certify.samples.sample_set`.

    Notes
    -----
    f of (5) and φ of (6) depend on the design only through k_p, k_v and the nominal arm, so
    the cache is keyed by those values (and the scenario's sections).
    """
    key = (scenario.verify, scenario.uncertainty, scenario.simulation.t_final,
           scenario.flnn, scenario.trajectory, digest([design.kp, design.kv], design.p0))
    return _base_samples(Keyed(key, (scenario, design)))


@cached(maxsize=8)
def _base_samples(keyed: Keyed) -> SampleSet:
    scenario, design = keyed.value
    return sample_set(scenario, design)


def _best_gamma_fixed(certificate_kwargs: dict, W_norm: float, eps_N: float) -> float:
    """γ minimising the thm1 bound for a fixed (‖W‖, ε_N)."""

    lam_min_Q = certificate_kwargs["lam_min_Q"]

    def objective(log_gamma):
        n = theorem1_numbers(W_norm=W_norm, eps_N=eps_N, gamma=math.exp(log_gamma),
                             **certificate_kwargs)
        return n["x_bound"] if n["applies"] and n["lam"] > 0 else math.inf

    grid = np.linspace(math.log(lam_min_Q) - 8, math.log(lam_min_Q) - 1e-9, 400)
    vals = [objective(g) for g in grid]
    i = int(np.argmin(vals))
    res = minimize_scalar(objective, bounds=(grid[max(i - 1, 0)], grid[min(i + 1, 399)]),
                          method="bounded", options={"xatol": 1e-12})
    return math.exp(float(res.x)) if res.fun <= vals[i] else math.exp(float(grid[i]))


def _thm1_kwargs(certificate: Theorem1Certificate) -> dict:
    return {"lam_min_Q": certificate.lam_min_Q, "lam_max_P": certificate.lam_max_P,
            "lam_min_P": certificate.lam_min_P, "PB_norm": certificate.PB_norm,
            "c0": certificate.c0, "kappa": certificate.kappa, "nu": certificate.nu,
            "lam_max_F_inv": certificate.lam_max_F_inv,
            "lam_min_F_inv": certificate.lam_min_F_inv}


def _weight_fit(samples, scenario, design, rho, W0=None):
    """A Theorem 1 weight fit with the local search (warm-started)."""
    def fit(s, previous):
        start = W0 if previous is None else previous.W
        return fit_ideal_weights(s, kappa=design.kappa, rho=rho, W0=start)
    return fit_with_search(samples, scenario, design, fit)


def _base_fit(samples: SampleSet, scenario: Scenario, design: ControllerDesign, rho: float):
    """:func:`_weight_fit` from no start on the base samples of S (cached: the default,
    the report, the fault runs and the re-check all start with this fit). f and φ, so the
    samples and the search, depend on the design only through k_p, k_v and the nominal arm;
    the fit also on ρ and κ."""
    key = (scenario.verify, scenario.uncertainty, scenario.simulation.t_final, scenario.flnn,
           scenario.trajectory, digest([rho, design.kappa, design.kp, design.kv], design.p0))
    return _base_fit_cached(Keyed(key, (samples, scenario, design, rho)))


@cached(maxsize=8)
def _base_fit_cached(keyed: Keyed):
    samples, scenario, design, rho = keyed.value
    return _weight_fit(samples, scenario, design, rho)


def _with_search(certificate, log: dict):
    return replace(certificate, fit={**certificate.fit, "search": log})


@dataclass
class _Work:
    """The state of one controller's verification while its certificates are built."""

    scenario: Scenario
    theorem: Theorem
    design: ControllerDesign
    fn: ClosedLoop
    spec: RunSpec
    samples: SampleSet
    tighten: bool
    base_certs: list
    workers: int = 2
    log: object = print
    prove: bool = True
    scan: bool = True
    true_samples: SampleSet | None = None
    true_arm: object = None
    bounds: object = None
    tight_cert: object = None
    opt: dict | None = None
    new_design: ControllerDesign | None = None
    new_run: RunData | None = None

    def tightened_run(self, P: np.ndarray) -> None:
        """The controller of P and its default run (joined into S for Theorem 2)."""
        scenario, fn, spec = self.scenario, self.fn, self.spec
        d = controller_design(scenario, P=P, c0=self.design.c0, m=self.design.m)
        r = integrate(fn=fn, scenario=scenario, design=d, spec=spec)
        if self.theorem == Theorem.THM2:
            self.samples = join_runs(self.samples, scenario, d,
                                     ((r.t, x_of(scenario, r.t, r.s), spec.p),))
        self.new_design, self.new_run = d, r


CERTIFIABILITY_SCALES = (0.125, 1.0, 8.0, 32.0)
"""Box scales (times the scenario's x_box) at which Theorem 1's closure is proved impossible
for every W, ε_N and γ (:mod:`flnn_sym.certify.certifiability`)."""

CERTIFIABILITY_SAMPLES = 256
"""Sobol points per nested scale of each box for the LP lower bound (fewer points only weaken
the bound, never invalidate it)."""


def certifiability(scenario: Scenario, design: ControllerDesign, Q: np.ndarray) -> dict:
    """Whether any Theorem 1 certificate can close for this controller, at each box scale.

    Parameters
    ----------
    scenario : Scenario
        S (its box is scaled), the model.
    design : ControllerDesign
        The controller (P, F, κ, ν, c₀).
    Q : (4, 4) ndarray
        The Q its P solves for.

    Returns
    -------
    dict
        ``scales`` (one row per scale: the proved residual bound b, r, the region's least
        extent and whether closure is impossible), ``impossible`` (at every scale),
        ``method``.

    Notes
    -----
    Cached by the scenario sections and the design numbers the scan depends on.
    """
    # the scan sets its own sample count, so scenarios that differ only in it share the proof
    cfg = replace(scenario.verify, samples=CERTIFIABILITY_SAMPLES)
    # f and φ depend on the design through k_p, k_v and the nominal arm, the closure bound
    # through P, F, κ, ν and c₀ (not m): a design that differs only in m shares the proof
    key = (cfg, scenario.uncertainty, scenario.simulation.t_final, scenario.flnn,
           scenario.trajectory, digest([design.kp, design.kv, design.kappa, design.nu,
                                        design.c0], design.p0, design.P, design.F, Q))
    return _certifiability(Keyed(key, (scenario, design, np.asarray(Q, dtype=float))))


def residual_bounds(scenario: Scenario, design: ControllerDesign) -> list[tuple]:
    """The proved residual lower bound (every W) at each box scale of the scan.

    Parameters
    ----------
    scenario : Scenario
        S (its x-box is scaled by each of :data:`CERTIFIABILITY_SCALES`), the model.
    design : ControllerDesign
        The controller (only k_p, k_v and the nominal arm enter f and φ).

    Returns
    -------
    list of tuple
        ``(scale, box, bound)`` with the :class:`flnn_sym.certify.certifiability.ResidualLowerBound`
        on :data:`CERTIFIABILITY_SAMPLES` Sobol points per nested scale of that box.

    Notes
    -----
    The part of the scan that does not depend on P, F, κ, ν, c₀: a tuner evaluates the
    closure of many designs against the same bounds, and the tightened Q shares the
    paper's. Cached by the scenario sections and k_p, k_v and the nominal arm.
    """
    return list(_residual_bounds(Keyed(_bounds_key(scenario, design), (scenario, design, None))))


def _bounds_key(scenario: Scenario, design: ControllerDesign) -> tuple:
    cfg = replace(scenario.verify, samples=CERTIFIABILITY_SAMPLES)
    return (cfg, scenario.uncertainty, scenario.simulation.t_final, scenario.flnn,
            scenario.trajectory, digest([design.kp, design.kv], design.p0))


def _bounds_in_second(*, scenario: Scenario) -> list:
    """:func:`residual_bounds` for the scenario's design, in the second process."""
    return residual_bounds(scenario, controller_design(scenario))


def _seed_bounds(scenario: Scenario, design: ControllerDesign, bounds: list) -> None:
    """Enter bounds the second process computed (the same function on the same values) in
    :func:`residual_bounds`' cache, so that the certificates here use them."""
    _residual_bounds(Keyed(_bounds_key(scenario, design), (scenario, design, tuple(bounds))))


@cached(maxsize=8)
def _residual_bounds(keyed: Keyed) -> tuple:

    scenario, design, given = keyed.value
    if given is not None:
        return given
    out = []
    progress = Progress("certifiability scan (LP lower bounds for every W)",
                        measure=f"of {len(CERTIFIABILITY_SCALES)} box scales done")
    for scale in CERTIFIABILITY_SCALES:
        box = tuple(scale * v for v in scenario.verify.x_box)
        scaled = replace(scenario, verify=replace(scenario.verify, x_box=box,
                                                  samples=CERTIFIABILITY_SAMPLES))
        samples = sample_set(scaled, design)
        out.append((scale, box, residual_lower_bound(samples, evaluate=model_evaluator(
            samples, scenario=scaled, design=design))))
        progress.update(len(out) / len(CERTIFIABILITY_SCALES))
    progress.close()
    return tuple(out)


@cached(maxsize=8)
def _certifiability(keyed: Keyed) -> dict:

    scenario, design, Q = keyed.value
    rows = []
    for scale, box, bound in residual_bounds(scenario, design):
        closure = closure_lower_bound(bound, design=design, Q=Q, x_box=box)
        rows.append({"scale": scale, "b": bound.b, "r": bound.r, "lp_value": bound.lp_value,
                     "support": list(bound.support), **closure.as_dict()})
    return {"scales": rows, "impossible": all(r["closes_impossible"] for r in rows),
            "method": "LP dual on samples of S re-evaluated in interval arithmetic (every W), "
                      "closure lower bound over every gamma (exact)"}


EPS_RTOL = 0.05
"""Target gap of a new branch and bound of ε_N (the proof is sound at any gap)."""

EPS_SECONDS = 600.0
"""Time limit per worker of a new branch and bound of ε_N (sound when it is hit; the gap is
then larger); ``$FLNN_SYM_EPS_SECONDS`` overrides it."""


def _eps_seconds() -> float:
    raw = os.environ.get("FLNN_SYM_EPS_SECONDS")
    if raw is None:
        return EPS_SECONDS
    try:
        value = float(raw)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ScenarioError("FLNN_SYM_EPS_SECONDS", f"must be a positive number of seconds "
                                                    f"(got {raw!r})")
    return value


def true_arm_scenario(scenario: Scenario) -> Scenario:
    """The scenario with its uncertainty box shrunk to the true arm: S for the reading of
    Theorem 1 "for the plant there is an ideal W" (f, W and ε_N of the true arm alone).

    Parameters
    ----------
    scenario : Scenario
        The scenario.

    Returns
    -------
    Scenario
        The same scenario, ``uncertainty`` a point box at ``robot_true``.

    Notes
    -----
    Used for the samples, the fit, the proof of ε_N and the certifiability scan of the
    ``true arm`` certificate only; c₀ and m stay those of the whole box (the controller's).
    """

    point = {n: ParamRange(lo=float(v), hi=float(v))
             for n, v in zip(PARAM_NAMES, scenario.robot_true.vector(), strict=True)}
    return replace(scenario, uncertainty=UncertaintyBox(**point))


def _eps_proof_set(scenario: Scenario):
    """S of Theorem 1's ε_N as the prover's box: the x-box, every arm of the uncertainty box,
    the disturbance range and t in [0, T] (the samples' horizon; no limsup is claimed)."""

    return proof_set(scenario, time="horizon")


def proved_eps(scenario: Scenario, W: np.ndarray, *, hint: dict | None = None,
               workers: int = 2, log=print) -> dict:
    """A proof of ε_N for the weights W on S (stored, transferred or computed).

    Parameters
    ----------
    scenario : Scenario
        S and the model.
    W : (N, 2) ndarray
        The ideal weights.
    hint : dict or None
        A point of large residual (:meth:`SampleSet.describe`), to start the lower bound.
    workers : int
        Processes of a new branch and bound.
    log : callable
        Receives a line when a proof is computed.

    Returns
    -------
    dict
        The ``eps_N`` entry of a certificate's ``proof``: ``status`` (``proved``),
        ``method``, the proved ``eps_N``, the prover's ``upper``, ``lower`` (attained),
        ``gap``, ``time`` (the statement of the time domain), its cost and provenance.

    Notes
    -----
    :func:`flnn_sym.proof.store.proved_eps_N` does the work and the caching.
    """

    ps = _eps_proof_set(scenario)
    hints = None
    if hint:
        point = {"t": hint["t"], "e1": hint["e"][0], "e2": hint["e"][1],
                 "de1": hint["de"][0], "de2": hint["de"][1]}
        point.update(hint.get("arm", {}))
        if all(n in point for n in ps.names):
            hints = np.array([[point[n] for n in ps.names]], dtype=float)
    proof = proved_eps_N(ps, W, rtol=EPS_RTOL, workers=workers, time_limit=_eps_seconds(),
                         hints=hints, log=log)
    d = proof.as_dict()
    transfer = (f" + √N‖W − W_c‖_F = {proof.transfer:.3g} (a stored proof for nearby "
                f"weights W_c; every φ_i is in (0, 1), so ‖φ‖ < √N)" if proof.transfer else "")
    true_arm = bool(np.array_equal(scenario.uncertainty.lower(),
                                   scenario.uncertainty.upper()))
    arms = "the true arm" if true_arm else "every arm of the box"

    method = (f"branch and bound over S in outward-rounded affine arithmetic "
              f"(flnn_sym.proof; {libm_check().summary()}): "
              f"‖f − Wᵀφ‖ <= {proof.bound.upper:.8g}{transfer} on "
              f"{d['time']['statement']}, {arms}, every disturbance in range; "
              f"attained {proof.bound.lower:.8g} (gap {proof.bound.gap:.2%}), "
              f"{proof.bound.boxes} boxes")
    return {**d, "status": "proved", "method": method, "direction": "upper",
            "arms": "true" if true_arm else "box"}


def _optimality(proof: dict, eps_N: float, W_norm: float) -> None:
    """Add to a proved ε_N the least largest residual any W can have on S (the LP bound
    b − r‖W‖ at the scenario's box) and the relative gap of ε_N above it."""
    if "eps_N" not in proof:
        return
    lp = next(r for r in proof["certifiability"]["scales"] if r["scale"] == 1.0)
    any_W = lp["b"] - lp["r"] * W_norm
    proof["eps_N"]["lower_any_W"] = any_W
    proof["eps_N"]["optimality_gap"] = (eps_N - any_W) / any_W if any_W > 0 else None


def _thm1_certificates(work: _Work) -> None:
    """Theorem 1: the paper's certificate, then γ, then Q and γ tightened."""
    scenario, design = work.scenario, work.design
    cfg_Q = scenario.matrix("theorem1.Q")
    PB2 = float(np.linalg.norm(design.P[:, 2:4])) ** 2
    fits = {}
    fits["paper"], work.samples, logs = _base_fit(work.samples, scenario, design, PB2)
    search_logs = {"paper": logs}
    if work.tighten:
        paper_probe = theorem1_certificate(design=design, Q=cfg_Q, fit=fits["paper"],
                                           gamma=1.0, label="paper")
        front = pareto_front(work.samples, kappa=design.kappa,
                             rhos=PB2 * np.logspace(-1, 2, 8))
        gamma, j = optimise_gamma(front, **{k: v for k, v in _thm1_kwargs(
            paper_probe).items() if k != "lam_min_F_inv"})
        fits["gamma"], work.samples, search_logs["gamma"] = _weight_fit(
            work.samples, scenario, design, PB2 / gamma, front[j].W)
        opt = work.opt = optimise_Q(scenario, design, theorem=Theorem.THM1, front=front)
        work.tightened_run(opt["P"])
        fits["Q+gamma"], work.samples, search_logs["Q+gamma"] = _weight_fit(
            work.samples, scenario, work.new_design, opt["PB_norm"] ** 2 / opt["gamma"],
            front[opt["index"]].W)
    if work.bounds is not None and work.scan:
        _seed_bounds(scenario, design, work.bounds())     # the scan, from the second process
    # the fit's sampled maximum covers every sample; ε_N itself is proved on all of S
    for label, fit in fits.items():
        fit = cover_samples(fit, work.samples)
        d, Q = (work.new_design, work.opt["Q"]) if label == "Q+gamma" else (design, cfg_Q)
        proof, eps_N = _eps_proof(work, scenario, fit, d, Q,
                                  scan=(work.tighten or label == "paper") and work.scan)
        cert = _certificate(design=d, Q=Q, fit=fit, eps_N=eps_N, label=label, proof=proof,
                            search=search_logs[label], scope_scenario=scenario,
                            gamma=1.0 if label == "paper" else None)
        if label == "paper" and work.tighten:
            # the sharper analysis of the same controller, W and ε_N: the spectral ‖PB‖₂ in
            # the ε-step and γ optimised for it
            work.base_certs.extend((cert, _certificate(
                design=d, Q=Q, fit=fit, eps_N=eps_N, label="spectral", proof=proof,
                search=search_logs[label], scope_scenario=scenario, spectral=True)))
        elif label == "Q+gamma":
            work.tight_cert = cert
        else:
            work.base_certs.append(cert)


def _eps_proof(work: _Work, scenario: Scenario, fit, design: ControllerDesign, Q: np.ndarray,
               *, scan: bool) -> tuple[dict, float]:
    """The proof entries of a Theorem 1 certificate and its ε_N: the proved ε_N on
    ``scenario``'s S (or the fit's sampled one, without the proof), the certifiability scan
    (with ``scan``) and the optimality gap between them."""
    proof, eps_N = {}, fit.eps_N
    if work.prove:

        check = libm_check()
        if check.holds:
            proof["eps_N"] = proved_eps(scenario, fit.W, hint=fit.argmax,
                                        workers=work.workers, log=work.log)
            eps_N = proof["eps_N"]["eps_N"]
        else:
            work.log(f"verify: ε_N is not proved on this machine: {check.summary()}")
    if scan:
        proof["certifiability"] = certifiability(scenario, design, Q)
        _optimality(proof, eps_N, fit.W_norm)
    return proof, eps_N


def _certificate(*, design: ControllerDesign, Q: np.ndarray, fit, eps_N: float, label: str,
                 proof: dict, search: dict, scope_scenario: Scenario,
                 gamma: float | None = None, spectral: bool = False):
    """A Theorem 1 certificate, with γ optimised for its (‖W‖, ε_N) unless ``gamma`` is
    given, the fit's search log and its scope (on ``scope_scenario``'s S)."""
    if gamma is None:
        probe = theorem1_certificate(design=design, Q=Q, fit=fit, gamma=1.0, label=label,
                                     spectral=spectral)
        gamma = _best_gamma_fixed(_thm1_kwargs(probe), fit.W_norm, eps_N)
    cert = _with_search(theorem1_certificate(design=design, Q=Q, fit=fit, gamma=gamma,
                                             label=label, eps_N=eps_N, proof=proof,
                                             spectral=spectral), search)
    return replace(cert, scope=scope_of(cert, scope_scenario))


def _thm1_true_arm(work: _Work) -> None:
    """Theorem 1 for the true arm alone (the theorem's own reading: an ideal W for the plant):
    the paper's controller and Q, W fitted and ε_N proved on S with the true arm (or its
    result collected from the second process, which computed the same)."""
    if work.true_arm is not None:
        cert, samples = work.true_arm()
    else:
        cert, samples = _true_arm_certificate(scenario=work.scenario, design=work.design,
                                              prove=work.prove, workers=work.workers,
                                              log=work.log)
    work.base_certs.append(cert)
    work.true_samples = samples


def _true_arm_certificate(*, scenario: Scenario, design: ControllerDesign, prove: bool,
                          workers: int, log=print) -> tuple:
    """The ``true arm`` certificate and S of the true arm: needs nothing from the other
    certificates, so the second process can build it."""

    true_arm = true_arm_scenario(scenario)
    cfg_Q = true_arm.matrix("theorem1.Q")
    PB2 = float(np.linalg.norm(design.P[:, 2:4])) ** 2
    fit, samples, search = _base_fit(base_samples(true_arm, design), true_arm, design, PB2)
    fit = cover_samples(fit, samples)
    # _eps_proof reads only these three fields of the controller's work
    proof, eps_N = _eps_proof(SimpleNamespace(prove=prove, workers=workers, log=log),
                              true_arm, fit, design, cfg_Q, scan=True)
    return _certificate(design=design, Q=cfg_Q, fit=fit, eps_N=eps_N, label="true arm",
                        proof=proof, search=search, scope_scenario=scenario), samples


def _thm2_certificates(work: _Work) -> None:
    """Theorem 2: η of (23) proved for every x (so no box, and closure holds) and for its time
    domain (every t >= 0 when q_d and τ_d have a proved period, else [0, T]). The headline
    certificate covers every arm of the uncertainty box (the user does not know the true
    arm); the one for the simulated (true) arm follows. δ₂ does not depend on Q, so Q is
    optimised first."""
    scenario, design = work.scenario, work.design
    if work.tighten:
        work.opt = optimise_Q(scenario, design, theorem=Theorem.THM2, delta2=1.0)
        work.tightened_run(work.opt["P"])
    cfg_Q = scenario.matrix("theorem1.Q")
    eta = prove_eta(scenario, arms="box")
    # "global": η holds for every x (the structural bound); its time domain is eta.domain
    proof = {"eta": {**eta.as_dict(), "global": True}}
    work.base_certs.append(_scoped(theorem2_certificate(
        design=design, Q=cfg_Q, fit=eta, label="paper", proof=proof), scenario))
    eta_true = prove_eta(scenario, arms="true")
    work.base_certs.append(_scoped(theorem2_certificate(
        design=design, Q=cfg_Q, fit=eta_true, label="simulated arm",
        proof={"eta": {**eta_true.as_dict(), "global": True}}), scenario))
    if work.tighten:
        cert = work.tight_cert = _scoped(theorem2_certificate(
            design=work.new_design, Q=work.opt["Q"], fit=eta, label="Q", proof=proof),
            scenario)
        work.opt = {**work.opt, "bound": work.opt["bound"] * math.sqrt(cert.delta),
                    "paper_bound": work.opt["paper_bound"] * math.sqrt(cert.delta)}


def _scoped(certificate, scenario: Scenario):
    """The certificate with its own S and time domain (:func:`scope_of`) attached."""
    return replace(certificate, scope=scope_of(certificate, scenario))


def _subject(work: _Work, *, design: ControllerDesign, certificates: list, run: RunData,
             label: str) -> list[CertificateVerification]:
    """Check every certificate on one default run (of ``design``)."""
    scenario, fn = work.scenario, work.fn
    sim = scenario.simulation
    out = []
    for certificate in certificates:
        # a certificate for the true arm alone is checked on S of the true arm
        true_arm = getattr(certificate, "proof", {}).get("eps_N", {}).get("arms") == "true"
        static = static_checks(certificate, scenario=true_arm_scenario(scenario) if true_arm
                               else scenario, design=design,
                               samples=work.true_samples if true_arm else work.samples)
        chain = chain_function(fn, certificate, design, rtol=sim.rtol, atol=sim.atol)
        checks, numbers = run_checks(certificate, run=run, chain=chain, scenario=scenario,
                                     static=static, neurons=fn.neurons,
                                     controller=work.theorem, series=True, fn=fn,
                                     design=design)
        out.append(CertificateVerification(label=certificate.label, design=label,
                                           certificate=certificate, static=static,
                                           checks=tuple(checks), numbers=numbers))
    return out


def _check_applies(scenario: Scenario, theorem: Theorem) -> None:
    lam_min_Q = float(np.linalg.eigvalsh(scenario.matrix("theorem1.Q"))[0])
    if theorem == Theorem.THM1 and lam_min_Q <= 1:
        raise ScenarioError("theorem1.Q", f"must have λ_min(Q) > 1 for Theorem 1 to apply "
                                          f"(got λ_min(Q) = {lam_min_Q:.6g}): λ = (λ_min(Q) − 1)"
                                          f"/λ_max(P) would not be positive, so (19) would "
                                          f"give no decay and no ultimate bound")


def _verify_controller(*, scenario: Scenario, theorem: Theorem, base_design: ControllerDesign,
                       monte_carlo: int, seed: int, runner: Runner, tighten: bool,
                       fault: str | None, log, proof_workers: int = 2,
                       prove_eps: bool = True, true_arm=None,
                       bounds=None) -> ControllerVerification:
    """One controller: simulate, build S and the certificates, check them (and Monte Carlo);
    ``true_arm`` and ``bounds`` collect Theorem 1's true-arm certificate and the residual
    bounds of the scan from the second process."""
    wall: dict = {}
    start = time.perf_counter()
    _check_applies(scenario, theorem)
    design = fault_design(fault, scenario, base_design)
    fn = closed_loop(theorem, scenario.flnn, scenario.trajectory,
                     flip_weight_sign=fault == "weight_sign")
    spec = default_spec(scenario, 3.0 * max(iv.hi for iv in scenario.verify.disturbance)
                        if fault == "disturbance" else 1.0)
    default_run = integrate(fn=fn, scenario=scenario, design=design, spec=spec)
    if default_run.failure:
        log(f"verify: {theorem}: the default run stopped early: {default_run.failure}")
    specs = draw_runs(scenario, monte_carlo, seed) if monte_carlo else []
    context = MonteCarloContext(scenario=scenario, controller=theorem, design=design,
                                flip_weight_sign=fault == "weight_sign")
    mc_states = runner.map(simulate_task, specs, context, f"{theorem}: simulate") \
        if specs else []
    wall["simulate"] = time.perf_counter() - start
    t0 = time.perf_counter()
    # Theorem 1 fits W on samples of S that no run contributed to, so that the checks of ε
    # along the runs use states held out from the fit (ε_N is proved on the box, or without
    # the proof sampled on S); Theorem 2's η does not rest on samples, and its check on S
    # also looks at the runs' states
    samples = base_samples(scenario, design)
    prove = prove_eps and fault is None
    if theorem == Theorem.THM2:
        runs_for_S = [(default_run.t, x_of(scenario, default_run.t, default_run.s), spec.p)]
        runs_for_S += [(t, x, specs[i].p) for i, (_, t, x, _) in enumerate(mc_states)]
        samples = join_runs(samples, scenario, design, tuple(runs_for_S))
    wall["samples"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    work = _Work(scenario=scenario, theorem=theorem, design=design, fn=fn, spec=spec,
                 samples=samples, tighten=tighten and fault is None, base_certs=[],
                 workers=proof_workers, log=log,
                 prove=prove, scan=fault is None, true_arm=true_arm, bounds=bounds)
    (_thm1_certificates if theorem == Theorem.THM1 else _thm2_certificates)(work)
    if theorem == Theorem.THM1 and work.tighten and work.prove and not monte_carlo:
        # Monte Carlo runs draw arms from the box, which the true-arm reading does not cover
        _thm1_true_arm(work)
    # a fault goes into the certificate of the simulated arm where there is one (Theorem 2):
    # the η of every arm of the box has slack for this arm that may hide a halved η
    target = next((i for i, c in enumerate(work.base_certs)
                   if c.scope.get("arm", {}).get("kind") == "point"), 0) \
        if theorem == Theorem.THM2 else 0
    work.base_certs[target] = fault_certificate(fault, work.base_certs[target])
    wall["certificate"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    certificates = _subject(work, design=design, certificates=work.base_certs,
                            run=default_run, label="scenario")
    runs, tightened = {"base": default_run}, None
    if work.tight_cert is not None:
        certificates += _subject(work, design=work.new_design, certificates=[work.tight_cert],
                                 run=work.new_run, label="tightened Q")
        runs["tightened"] = work.new_run
        tightened = {"design": work.new_design, "optimisation": work.opt}
    wall["checks"] = time.perf_counter() - t0
    summary = None
    if specs:
        t0 = time.perf_counter()
        # Monte Carlo runs draw arms from the box: only a certificate for every arm of the
        # box covers them (the one for the simulated arm alone does not)
        base = [(c, v) for c, v in zip(work.base_certs, certificates[:len(work.base_certs)],
                                       strict=True)
                if not c.scope or all(arm_in_scope(c.scope, s.p) for s in specs)]
        context = replace(context, certificates=tuple(c for c, _ in base),
                          statics=tuple(v.static for _, v in base))
        records = runner.map(check_task, specs, context, f"{theorem}: check")
        summary = MonteCarloSummary(records=tuple(records),
                                    labels=tuple(c.label for c, _ in base))
        wall["monte_carlo_checks"] = time.perf_counter() - t0
    return ControllerVerification(theorem=theorem, design=design,
                                  sample_counts=work.samples.counts(),
                                  certificates=tuple(certificates), runs=runs,
                                  tightened=tightened, monte_carlo=summary, wall=wall)


def _applies(scenario: Scenario, theorems: tuple) -> bool:
    """Whether every theorem applies (else the verification stops at once, as it would
    serially, and no second process is started)."""
    try:
        for theorem in theorems:
            _check_applies(scenario, theorem)
    except ScenarioError:
        return False
    return True


def _second_tasks(theorems: tuple, *, common: dict) -> dict:
    """What the second process computes while this one builds Theorem 1's other
    certificates, in the order they are needed: the residual bounds of Theorem 1's
    certifiability scan (without a fault), Theorem 1's true-arm certificate (when the
    verification builds it: tightened, proved, no fault and no Monte Carlo, as in
    :func:`_verify_controller`) and Theorem 2's whole verification (when Theorem 1 is
    verified too)."""
    tasks = {}
    if Theorem.THM1 in theorems and common["fault"] is None:
        tasks["bounds"] = (_bounds_in_second, {"scenario": common["scenario"]})
    if (Theorem.THM1 in theorems and common["tighten"] and common["prove_eps"]
            and common["fault"] is None):
        tasks["true arm"] = (_true_arm_in_second, {"scenario": common["scenario"],
                                                   "workers": common["proof_workers"]})
    if Theorem.THM1 in theorems and Theorem.THM2 in theorems:
        tasks[Theorem.THM2] = (_thm2_in_second, dict(common))
    return tasks


def _true_arm_in_second(*, scenario: Scenario, workers: int, log=print) -> tuple:
    """:func:`_true_arm_certificate` for the scenario's design, in the second process."""
    return _true_arm_certificate(scenario=scenario, design=controller_design(scenario),
                                 prove=True, workers=workers, log=log)


def _thm2_in_second(*, log=print, **common) -> ControllerVerification:
    """:func:`_verify_controller` of Theorem 2 (no Monte Carlo), in the second process."""
    with Runner(workers=1, scheduler=None) as runner:
        return _verify_controller(theorem=Theorem.THM2,
                                  base_design=controller_design(common["scenario"]),
                                  runner=runner, log=log, **common)


@reports_to_log
def verify(*, scenario: Scenario, controllers: tuple[str, ...] = THEOREMS,
           monte_carlo: int = 0, seed: int = 0, workers: int | None = None,
           scheduler: str | None = None, tighten: bool = True, fault: str | None = None,
           prove_eps: bool = True, log=print) -> VerifyReport:
    """Verify the ultimate bounds of Theorems 1 and 2 against simulated trajectories.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its ``[verify]`` section defines S and the Monte Carlo ranges).
    controllers : tuple of str or Theorem
        ``thm1`` and/or ``thm2``.
    monte_carlo : int
        Number of Monte Carlo runs (0: the default run only).
    seed : int
        Root seed of the Monte Carlo draws.
    workers : int or None
        Local worker processes (default: the number of cores; 1 runs in-process). Without
        Monte Carlo, 2 or more put the residual bounds of Theorem 1's scan, its ``true arm``
        certificate and Theorem 2's verification in a second process (same results).
    scheduler : str or None
        Address of a Dask scheduler; when given, the runs go to that cluster.
    tighten : bool
        Also optimise γ (Theorem 1) and Q (both) and verify the tightened certificates.
    fault : str or None
        Inject one of :data:`FAULTS` (no tightening, no proof of ε_N and no certifiability
        scan then: the run shows which check catches the fault, with ε_N sampled on S, as
        labelled).
    prove_eps : bool
        Prove Theorem 1's ε_N on S (:func:`proved_eps`; stored proofs are reused). Without
        it ε_N is the maximum over the samples and the runs, labelled ``sampled``.
    log : callable
        Receives progress lines: the long proofs' announcements and progress too
        (:mod:`flnn_sym.progress`; :func:`flnn_sym.progress.quiet_log` silences them, and a
        bar shows on stderr when it is a terminal).

    Returns
    -------
    VerifyReport
        The typed results (``verify.json`` is its :meth:`~VerifyReport.as_dict`).

    Raises
    ------
    ScenarioError
        When Theorem 1 does not apply (λ_min(Q) <= 1) or ``fault`` is unknown.
    SchedulerError
        When ``scheduler`` names no Dask scheduler that answers (checked first, before any
        work: :func:`~flnn_sym.verify.montecarlo.check_scheduler`).

    Notes
    -----
    The certificate (18) is built on S joined with every simulated state in S; every check
    of :data:`CHECK_TITLES` runs on the default run and on every Monte Carlo run, and the
    same seed gives the same results on a local pool and on Dask (one seed per run).
    """
    if fault is not None and fault not in FAULTS:
        raise ScenarioError("--fault", f"must be one of {', '.join(FAULTS)} (got {fault!r})")
    if scheduler is not None:
        check_scheduler(scheduler)
    theorems = tuple(Theorem(c) for c in controllers)
    if fault == "lambda_no_minus_one" and Theorem.THM1 not in theorems:
        raise ScenarioError("--fault", "lambda_no_minus_one applies to Theorem 1 only")
    workers = (os.cpu_count() or 1) if workers is None else workers
    t_start = time.perf_counter()
    common = {"scenario": scenario, "monte_carlo": monte_carlo, "seed": seed,
              "tighten": tighten, "fault": fault, "proof_workers": max(1, min(workers, 4)),
              "prove_eps": prove_eps}
    tasks = _second_tasks(theorems, common=common) \
        if workers > 1 and not monte_carlo and _applies(scenario, theorems) else {}
    with contextlib.ExitStack() as stack:
        second = stack.enter_context(SecondProcess(list(tasks.values()))) if tasks else None
        pending = dict(zip(tasks, second.pending, strict=True)) if tasks else {}
        base_design = controller_design(scenario)
        wall: dict = {"inertia_bounds_and_design": time.perf_counter() - t_start}
        runner = stack.enter_context(Runner(workers=workers if monte_carlo > 1 else 1,
                                            scheduler=scheduler if monte_carlo else None))
        fetch = {name: functools.partial(second.result, pending[name], log)
                 for name in ("true arm", "bounds") if name in pending}
        results = tuple(second.result(pending[theorem], log) if theorem in pending else
                        _verify_controller(theorem=theorem, base_design=base_design,
                                           runner=runner, log=log, **common,
                                           **({"true_arm": fetch.get("true arm"),
                                               "bounds": fetch.get("bounds")}
                                              if theorem == Theorem.THM1 else {}))
                        for theorem in theorems)
    for res in results:
        wall[res.theorem] = res.wall
    wall["total"] = time.perf_counter() - t_start
    return VerifyReport(scenario=scenario.name, fault=fault, monte_carlo_runs=monte_carlo,
                        seed=seed, controllers=results, wall_times=wall)
