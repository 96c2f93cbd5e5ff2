"""Automatic verification of the λ, δ ultimate bounds against simulated trajectories.

Stage after :mod:`flnn_sym.certificate`. For a controller (``thm1`` or ``thm2``) it simulates
the default run (and, with Monte Carlo, runs drawn from the scenario's ranges), builds the
certificate on S joined with the visited states, and checks, at every output sample:

1. ``vdot_fd``: the exact V̇ (∇V · the closed-loop right-hand side) equals a central finite
   difference of V(t), within a tolerance derived from the difference's truncation error;
2. ``chain.eq15``, ``chain.15_16``, ``chain.16_17``, ``chain.17_19``: V̇ = (15) <= (16) <=
   (17) <= −λV + δ (19), each link separately (with an exact algebraic proof where the link
   is state-independent algebra);
3. ``comparison_20``: V(t) <= δ/λ + (V(0) − δ/λ)e^{−λt} (20);
4. ``ultimate_bound``: ‖x(t)‖ within the envelope √(2V̄(t)/λ_min(P)) and inside the
   ultimate bound at the end, with the observed and predicted entry times;
5. ``assumption.*``: ‖ε‖ <= ε_N (or ‖f‖ <= η, Δ̂ᵀΨ >= 0), λ_min(Q) > γ, c₀ and m valid
   for the true M, and the run inside S;
6. ``closure``: {V <= max(V(0), δ/λ)} projected on x lies inside S's box (exact arithmetic).

Every verdict is ``proved`` (exact or interval arithmetic), ``held on samples``,
``violated`` (with the counterexample, re-evaluated there) or ``inconclusive`` (with the
reason). :func:`verify` runs everything; :func:`write_verify` writes ``verify.json``,
``verify.md`` and the figures. :data:`FAULTS` are deliberately broken designs that the
checks must reject.
"""

from __future__ import annotations

import concurrent.futures
import functools
import hashlib
import io
import math
import multiprocessing
import os
import sys
import threading
import time
from dataclasses import dataclass, field, replace
from fractions import Fraction
from pathlib import Path

import casadi as ca
import numpy as np

from .certificate import (
    SampleSet,
    Theorem1Certificate,
    closure_extent,
    cover_samples,
    exact_level,
    fit_eta,
    fit_ideal_weights,
    fit_with_search,
    join_runs,
    model_error_function,
    optimise_gamma,
    optimise_Q,
    pareto_front,
    sample_set,
    theorem1_certificate,
    theorem1_numbers,
    theorem2_certificate,
)
from .controller import (
    ConstantsLayout,
    ControllerDesign,
    ControllerFunctions,
    controller_design,
    controller_functions,
    initial_state,
    unpack_state,
)
from .dynamics import model_functions
from .error_system import lyapunov_design, state_matrices
from .exact import is_positive_definite as exact_positive_definite
from .files import json_text, write_bytes, write_text
from .inertia import inertia_bounds
from .scenario import PARAM_NAMES, Scenario, ScenarioError

__all__ = [
    "PROVED",
    "SAMPLED",
    "VIOLATED",
    "INCONCLUSIVE",
    "STATUSES",
    "CHECK_TITLES",
    "STEPS",
    "FAULTS",
    "ROUNDING_RTOL",
    "FD_SAFETY",
    "FD_REFINE",
    "FD_REFINE_MAX",
    "GLOBAL_ERROR_FACTOR",
    "LYAP_CONSISTENCY_RTOL",
    "LATE_FRACTION",
    "ENTRY_SLACK",
    "CheckResult",
    "RunData",
    "RunSpec",
    "VerifyReport",
    "closed_loop",
    "integrate",
    "chain_function",
    "static_checks",
    "run_checks",
    "combine",
    "draw_runs",
    "verify",
    "write_verify",
    "exit_code",
]

PROVED = "proved"
SAMPLED = "held on samples"
VIOLATED = "violated"
INCONCLUSIVE = "inconclusive"
STATUSES = (PROVED, SAMPLED, INCONCLUSIVE, VIOLATED)
"""Verdicts, from best to worst; a combined verdict is the worst of its parts."""

ROUNDING_RTOL = 1e-9
"""Floating-point slack of a link that holds exactly in real arithmetic: violated only when
rhs − lhs < −ROUNDING_RTOL · (sum of the magnitudes of every term of both sides). Double
rounding of a few hundred operations is ~1e-13 relative; 1e-9 leaves room for the
cancellation in V̇ and is still far below any modelling fault (those are O(1) relative)."""

FD_SAFETY = 2.0
"""Factor on the truncation-error estimate of the central difference. For a smooth V,
(V(t+h) − V(t−h))/(2h) − V̇(t) = (h²/6)V‴(ξ); the estimate (h²/6)V‴ ≈ (V̇(t+h) − 2V̇(t) +
V̇(t−h))/6 is the same quantity to leading order, so its maximum over the three neighbouring
samples times 2 covers the variation of V‴ across the stencil (and the kinks of |q| and of
the norms, where V̈ jumps and both sides are O(h·jump))."""

FD_REFINE = 16
"""Where the output grid under-resolves V (a fast transient, e.g. the first milliseconds
while Ŵ and the stiff robust term start up), the finite-difference check at that sample is
redone on a dense-output grid FD_REFINE times finer (and FD_REFINE² finer if needed),
re-integrated from the previous sample with the same integrator: the truncation error
(h²/6)V‴ falls by FD_REFINE², so a consistent trajectory passes and an inconsistent one
(V̇ not the derivative of the integrated V) still fails."""

FD_REFINE_MAX = 50
"""At most this many samples of one run are refined (the worst first); refining stops at the
first sample that fails on the finer grid too, so inconsistent data is rejected quickly."""

GLOBAL_ERROR_FACTOR = 10.0
"""Factor from CVODES's local error control (rtol·|s_i| + atol per state) to the global error
of the dense output, in the V error estimate Σ|∂V/∂s_i|(rtol|s_i| + atol). A tolerance study
on the default scenario (rtol 1e-8 against 1e-11) measured at most 2.0 (thm1) and 3.9
(thm2); 10 covers that with room, and the estimate is a small part of every tolerance."""

LYAP_CONSISTENCY_RTOL = 1e-10
"""‖AᵀP + PA + Q‖_F/‖Q‖_F above which the certificate's Q is not the one the controller's P
was solved for (error_system.LYAP_RTOL accepts 1e-12 for a solved P)."""

LATE_FRACTION = 0.5
"""The observed limsup ‖x‖ is the maximum over t >= LATE_FRACTION · t_final (as ``late`` in
:func:`flnn_sym.simulate.summarize`)."""

ENTRY_SLACK = 0.01
"""The predicted entry time is when the bound (20) guarantees ‖x‖ <= (1 + ENTRY_SLACK)·b; it
reaches b itself only as t → ∞ when V(0) > δ/λ."""

CHECK_TITLES = {
    "vdot_fd": (1, "exact V̇ = finite difference of V(t)", "(13)"),
    "chain.eq15": (2, "V̇ = (15)", "(15)"),
    "chain.15_16": (2, "(15) <= (16)", "(16)"),
    "chain.16_17": (2, "(16) <= (17)", "(17)"),
    "chain.17_19": (2, "(17) <= −λV + δ", "(19)"),
    "comparison_20": (3, "V(t) <= δ/λ + (V(0) − δ/λ)e^{−λt}", "(20)"),
    "ultimate_bound": (4, "‖x(t)‖ inside the envelope of (20) and the ultimate bound", "(20)"),
    "assumption.eps_N": (5, "‖ε‖ = ‖f − Wᵀφ‖ <= ε_N", "(9)"),
    "assumption.eta": (5, "‖f‖ <= η = δ₁ + δ₂‖x‖ + δ₃‖x‖²", "(23)"),
    "assumption.Delta_hat_Psi": (5, "Δ̂ᵀΨ >= 0", "(25)"),
    "assumption.lam_min_Q": (5, "λ_min(Q) > γ (γ = 1: λ_min(Q) > 1)", "(18)"),
    "assumption.c0": (5, "c₀ >= ‖I − M⁻¹‖_F for the true M", "(11)"),
    "assumption.m": (5, "m <= λ_min(M⁻¹) for the true M", "(11)"),
    "assumption.in_S": (5, "the run stays in S (x-box, arm box, disturbance range)", "(9)"),
    "closure": (6, "{V <= max(V(0), δ/λ)} projected on x lies inside S", "(20)"),
}
"""Check id → (number in the issue, statement, equation)."""

FAULTS = {
    "weight_sign": "the learning term of the weight law has its sign flipped: "
                   "Ŵ̇ = −Fφxᵀ PB − κFŴ instead of (12)",
    "P_other_Q": "the controller's P solves AᵀP + PA = −2Q, but the bound uses Q",
    "m_nominal": "m is taken from the nominal arm instead of the uncertainty box",
    "eps_underestimated": "ε_N (η for Theorem 2) is half the maximum residual on S",
    "lambda_no_minus_one": "λ = min{λ_min(Q)/λ_max(P), κ/λ_max(F⁻¹)}: the − 1 (γ) of "
                           "(λ_min(Q) − 1) is dropped",
    "disturbance": "the run is driven by 3× the largest disturbance the certificate covers",
}
"""Deliberately broken designs; each must be rejected (exit 1) with the right check named.
(``lambda_no_minus_one`` applies to Theorem 1 only.)"""

_EXPECTED = {"weight_sign": "chain.15_16", "P_other_Q": "chain.eq15",
             "m_nominal": "assumption.m", "eps_underestimated": "assumption.eps_N",
             "lambda_no_minus_one": "chain.17_19", "disturbance": "assumption.in_S"}

_OUTPUTS = ("V", "Vdot", "V_noise", "term_Q", "term_f", "term_I", "term_uc", "term_W",
            "term_Delta", "e15", "e16", "e17", "e19", "scale15", "scale16", "scale17",
            "scale19", "x_norm", "eps_norm", "f_norm", "eta", "psi", "lam_min_M_inv",
            "frob_I_M_inv", "W_tilde_norm", "Delta_tilde_norm",
            *(f"step{i}_{side}" for i in range(4) for side in ("lhs", "rhs", "scale")))

STEPS = {
    "thm1": (("weight law (12) cancels xᵀPBW̃ᵀφ: xᵀPBW̃ᵀφ + tr(W̃ᵀF⁻¹W̃̇) = κ tr(W̃ᵀŴ)", "eq"),
             ("approximation error: xᵀPBε <= ‖x‖‖PB‖ε_N", "le"),
             ("robust term (10): xᵀPB(I − M⁻¹)Ŵᵀφ + xᵀPBM⁻¹u_c <= νc₀", "le")),
    "thm2": (("weight law (26) cancels xᵀPBW̃ᵀφ: xᵀPBW̃ᵀφ + tr(W̃ᵀF⁻¹W̃̇) = κ₁tr(W̃ᵀŴ)", "eq"),
             ("Δ̂ law (27): −Δ̃ᵀΓ⁻¹Δ̂̇ = −‖BᵀPx‖Δ̃ᵀΨ + κ₂Δ̃ᵀΔ̂", "eq"),
             ("bound (23): xᵀPB(ε + (I − M⁻¹)Ŵᵀφ) <= ‖BᵀPx‖ΔᵀΨ", "le"),
             ("robust term (25): ‖BᵀPx‖Δ̂ᵀΨ + xᵀPBM⁻¹u_c <= ν", "le")),
}
"""The lemma steps from (15) to (16), checked one by one inside ``chain.15_16``: an ``eq``
step is an identity (up to rounding), an ``le`` step an inequality."""


# --------------------------------------------------------------------------- records
@dataclass(frozen=True)
class CheckResult:
    """The verdict of one check (over one run, or over the certificate alone).

    Parameters
    ----------
    id : str
        Key of :data:`CHECK_TITLES`.
    status : str
        One of :data:`STATUSES`.
    detail : str
        One line: what was checked and how it came out.
    worst : dict
        The worst sample: ``margin`` (rhs − lhs, or tolerance − |difference|),
        ``relative_margin``, ``t``, ``x``, ``lhs``, ``rhs`` and, for a violation,
        ``re_evaluated`` (both sides recomputed at that point alone).
    samples : int
        Samples checked (0 for a proof).
    parts : tuple of dict
        The parts it combines (``{"what", "status", "decisive"}``).

    Notes
    -----
    :func:`combine` gives the status of several parts; a sampled part is never a proof.
    """

    id: str
    status: str
    detail: str
    worst: dict = field(default_factory=dict)
    samples: int = 0
    parts: tuple = ()

    def as_dict(self) -> dict:
        """Return the check as a JSON-ready dict.

        Returns
        -------
        dict
            ``id, check (1–6), statement, equation, status, detail, samples, worst, parts``.

        Notes
        -----
        ``worst.margin`` is the check's worst margin.
        """
        number, statement, equation = CHECK_TITLES[self.id]
        return {"id": self.id, "check": number, "statement": statement,
                "equation": equation, "status": self.status, "detail": self.detail,
                "samples": self.samples, "worst": _jsonable(self.worst),
                "parts": [dict(p) for p in self.parts]}


@dataclass(frozen=True)
class RunSpec:
    """One run: initial error, true arm, disturbance amplitudes.

    Parameters
    ----------
    index : int
        −1 for the scenario's own run, 0… for Monte Carlo runs.
    e0, de0 : (2,) ndarray
        Initial error. [rad], [rad/s]
    p : (9,) ndarray
        True arm.
    d : (2,) ndarray
        Disturbance amplitudes (τ_d = d ∘ τ_d(t)).

    Notes
    -----
    Drawn by :func:`draw_runs` (one child seed each).
    """

    index: int
    e0: np.ndarray
    de0: np.ndarray
    p: np.ndarray
    d: np.ndarray

    def as_dict(self) -> dict:
        """Return the run's draws as a JSON-ready dict.

        Returns
        -------
        dict
            ``index, e0, de0, arm (varying parameters), d``.

        Notes
        -----
        All arm parameters are listed; the fixed ones equal the box's.
        """
        return {"index": self.index, "e0": [float(v) for v in self.e0],
                "de0": [float(v) for v in self.de0],
                "arm": {n: float(v) for n, v in zip(PARAM_NAMES, self.p, strict=True)},
                "d": [float(v) for v in self.d]}


@dataclass(frozen=True)
class RunData:
    """A closed-loop trajectory on the output grid (possibly cut short).

    Parameters
    ----------
    spec : RunSpec
        The run.
    t : (T,) ndarray
        Sample times. [s]
    s : (n, T) ndarray
        Augmented states.
    failure : str
        Empty when the run reached t_final; otherwise why it stopped (the samples up to the
        last good one are kept).

    Notes
    -----
    Produced by :func:`integrate`.
    """

    spec: RunSpec
    t: np.ndarray
    s: np.ndarray
    failure: str = ""


@dataclass(frozen=True)
class VerifyReport:
    """Everything :func:`write_verify` writes.

    Parameters
    ----------
    data : dict
        The content of ``verify.json`` (deterministic, but for ``wall_times_s``).
    series : dict
        Controller → certificate label → time series for the figures.
    exit_code : int
        0 every check holds, 1 a check is violated, 3 none violated but one inconclusive.

    Notes
    -----
    Produced by :func:`verify`.
    """

    data: dict
    series: dict
    exit_code: int


# --------------------------------------------------------------------------- helpers
def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_jsonable(v) for v in obj.tolist()]
    if isinstance(obj, (np.floating, float)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def combine(parts: list[tuple[str, str, bool]]) -> str:
    """Combine the verdicts of the parts of one check.

    Parameters
    ----------
    parts : list of (what, status, decisive)
        A decisive part covers every state (a proof); the others are samples.

    Returns
    -------
    str
        ``violated`` if any part is; else ``proved`` if a decisive part is proved; else
        ``inconclusive`` if any part is; else ``held on samples``.

    Notes
    -----
    A sampled part never turns into a proof: only a decisive part can.
    """
    statuses = [p[1] for p in parts]
    if VIOLATED in statuses:
        return VIOLATED
    if any(p[1] == PROVED and p[2] for p in parts):
        return PROVED
    if INCONCLUSIVE in statuses:
        return INCONCLUSIVE
    return SAMPLED


def _worst_status(statuses) -> str:
    rank = {s: i for i, s in enumerate(STATUSES)}
    return max(statuses, key=lambda s: rank[s]) if statuses else PROVED


def exit_code(statuses) -> int:
    """The exit code of a set of verdicts.

    Parameters
    ----------
    statuses : iterable of str
        Verdicts.

    Returns
    -------
    int
        1 if any is ``violated``, 3 if none is but one is ``inconclusive``, else 0.

    Notes
    -----
    Exit 2 (bad input, a theorem that does not apply) is raised before any check runs.
    """
    statuses = list(statuses)
    if VIOLATED in statuses:
        return 1
    if INCONCLUSIVE in statuses:
        return 3
    return 0


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        if isinstance(a, str):
            h.update(a.encode())
        else:
            h.update(np.ascontiguousarray(np.asarray(a, dtype=float)).tobytes())
    return h.hexdigest()[:16]


# --------------------------------------------------------------------------- closed loops
@functools.lru_cache(maxsize=16)
def closed_loop(controller: str, flnn, trajectory, *,
                flip_weight_sign: bool = False) -> ControllerFunctions:
    """The closed-loop functions of ``controller``, optionally with a broken weight law.

    Parameters
    ----------
    controller : str
        ``thm1`` or ``thm2``.
    flnn : FLNNConfig
        The network.
    trajectory : Trajectory
        q_d(t), τ_d(t).
    flip_weight_sign : bool
        Replace the weight law (12)/(26) Ŵ̇ = Fφxᵀ PB − κFŴ by Ŵ̇ = −Fφxᵀ PB − κFŴ (the
        fault ``weight_sign``).

    Returns
    -------
    ControllerFunctions
        :func:`flnn_sym.controller.controller_functions`, with ``rhs`` rebuilt from the public
        one for the fault: the Ŵ rows become −Ŵ̇ − 2κ vec(FŴ).

    Notes
    -----
    Negating F instead would flip both terms of (12) and make F⁻¹ in V indefinite: a
    different fault (it destabilises the σ-modification), so the learning term alone is
    flipped here. controller.py is not changed.
    """
    fn = controller_functions(controller, flnn, trajectory)
    if not flip_weight_sign:
        return fn
    n = fn.neurons
    layout = ConstantsLayout(n)
    t, s = ca.SX.sym("t"), ca.SX.sym("s", fn.state_size)
    p, d = ca.SX.sym("p", len(PARAM_NAMES)), ca.SX.sym("d", 2)
    k = ca.SX.sym("k", layout.size)
    K = layout.unpack(k)
    ds = fn.rhs(t, s, p, d, k)
    kappa = K["kappa1"] if controller == "thm2" else K["kappa"]
    W_hat = ca.reshape(s[4:4 + 2 * n], n, 2)
    flipped = -ds[4:4 + 2 * n] - 2 * kappa * ca.vec(K["F"] @ W_hat)
    parts = [ds[0:4], flipped]
    if controller == "thm2":
        parts.append(ds[4 + 2 * n:])
    rhs = ca.Function(f"flnn_{controller}_rhs_weight_sign_flipped", [t, s, p, d, k],
                      [ca.vertcat(*parts)], ["t", "s", "p", "d", "k"], ["ds"])
    return replace(fn, rhs=rhs)


_FUNCTION_CACHE: dict = {}
_INTEGRATORS: dict = {}
_CACHE_LOCK = threading.Lock()
"""Caches of built CasADi functions, keyed by the identity of the closed loop's rhs (each
entry keeps that rhs alive, so the identity cannot be reused) and digests of the numbers."""


def _integrator(fn: ControllerFunctions, k, p, d, dt: float, samples: int, rtol: float,
                atol: float) -> ca.Function:
    key = (id(fn.rhs), _digest(k, p, d), dt, samples, rtol, atol)
    with _CACHE_LOCK:
        if key in _INTEGRATORS:
            return _INTEGRATORS[key][1]
        if len(_INTEGRATORS) > 256:
            _INTEGRATORS.clear()
    x, tau, par = ca.SX.sym("x", fn.state_size), ca.SX.sym("tau"), ca.SX.sym("par", 1)
    dae = {"x": x, "t": tau, "p": par,
           "ode": fn.rhs(par[0] + tau, x, ca.DM(p), ca.DM(d), ca.DM(k))}
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 200_000,
            "error_on_fail": True, "disable_internal_warnings": True}
    grid = [dt * i for i in range(1, samples + 1)]
    integ = ca.integrator(f"flnn_verify_{fn.controller}_integrator", "cvodes", dae, 0.0, grid,
                          opts)
    with _CACHE_LOCK:
        _INTEGRATORS[key] = (fn.rhs, integ)
    return integ


def _x_of(fn: ControllerFunctions, scenario: Scenario, t: np.ndarray, s: np.ndarray):
    from .trajectory import trajectory_function

    traj = trajectory_function(scenario.trajectory).map(t.size)
    q_d, dq_d, _, _ = (np.array(v) for v in traj(t.reshape(1, -1)))
    return np.vstack([s[0:2] - q_d, s[2:4] - dq_d])


def integrate(*, fn: ControllerFunctions, scenario: Scenario, design: ControllerDesign,
              spec: RunSpec) -> RunData:
    """Integrate the closed loop ``fn`` with CVODES on the scenario's output grid.

    Parameters
    ----------
    fn : ControllerFunctions
        The closed loop (possibly broken, :func:`closed_loop`).
    scenario : Scenario
        Trajectory, horizon, tolerances, ``x_max``.
    design : ControllerDesign
        The constants ``k``.
    spec : RunSpec
        Initial error, arm, disturbance.

    Returns
    -------
    RunData
        The samples; a run that fails or whose ‖x‖ passes ``x_max`` is cut at its last good
        sample and says why.

    Notes
    -----
    The same integrator as :func:`flnn_sym.simulate.simulate` (CVODES BDF, the constants,
    arm and disturbance folded into the right-hand side, one call over the whole grid), so
    the sound closed loop reproduces ``simulate``; after a failure the run is re-integrated
    sample by sample to find the last good one.
    """
    sim = scenario.simulation
    n_steps = int(round(sim.t_final / sim.dt))
    grid = np.linspace(0.0, n_steps * sim.dt, n_steps + 1)
    k = design.constants()
    s0 = initial_state(scenario, fn.controller, e0=spec.e0, de0=spec.de0)
    integ = _integrator(fn, k, spec.p, spec.d, sim.dt, n_steps, sim.rtol, sim.atol)
    try:
        xf = np.array(integ(x0=s0, p=0.0)["xf"])
        s = np.hstack([s0.reshape(-1, 1), xf])
        ok = np.all(np.isfinite(s), axis=0)
        if ok.all():
            ok = np.linalg.norm(_x_of(fn, scenario, grid, s), axis=0) <= sim.x_max
        if ok.all():
            return RunData(spec=spec, t=grid, s=s)
    except RuntimeError:
        pass
    step = _integrator(fn, k, spec.p, spec.d, sim.dt, 1, sim.rtol, sim.atol)
    states, reason = [s0], ""
    for i in range(n_steps):
        try:
            nxt = np.array(step(x0=states[-1], p=grid[i])["xf"]).ravel()
        except RuntimeError:
            reason = f"CVODES gave up after t = {grid[i]:.4f} s"
            break
        if not np.all(np.isfinite(nxt)):
            reason = f"the state became non-finite after t = {grid[i]:.4f} s"
            break
        x_next = _x_of(fn, scenario, grid[i + 1:i + 2], nxt.reshape(-1, 1))
        if np.linalg.norm(x_next) > sim.x_max:
            reason = f"‖x‖ passed x_max = {sim.x_max:g} at t = {grid[i + 1]:.4f} s"
            break
        states.append(nxt)
    s = np.column_stack(states)
    return RunData(spec=spec, t=grid[:s.shape[1]], s=s, failure=reason)


# --------------------------------------------------------------------------- the chain
def _cert_key(certificate) -> str:
    extra = ([certificate.gamma, certificate.eps_N] if certificate.theorem == "thm1" else
             [*certificate.eta, *certificate.Delta, certificate.kappa1, certificate.kappa2,
              *np.ravel(certificate.Gamma)])
    return _digest(certificate.theorem, certificate.label, certificate.P, certificate.Q,
                   certificate.F, certificate.W,
                   [certificate.lam, certificate.delta, certificate.lam_min_Q,
                    certificate.PB_norm, certificate.c0, certificate.nu, *extra])


def chain_function(fn: ControllerFunctions, certificate, design: ControllerDesign, *,
                   rtol: float, atol: float) -> ca.Function:
    """Every quantity of the checks at one state, as a named CasADi function.

    Parameters
    ----------
    fn : ControllerFunctions
        The closed loop whose right-hand side gives V̇.
    certificate : Theorem1Certificate or Theorem2Certificate
        The claimed constants.
    design : ControllerDesign
        The controller's constants ``k``.
    rtol, atol : float
        Integrator tolerances (for the V error estimate ``V_noise``).

    Returns
    -------
    casadi.Function
        ``flnn_verify_chain_<thm>(t, s, p, d)`` with the outputs named in ``_OUTPUTS``:
        V of (13)/(28); V̇ = ∂V/∂t + ∂V/∂s · rhs (exact, by AD); the terms of (15) and
        e15 = (15), e16 = (16), e17 = (17), e19 = −λV + δ; their magnitude scales; ‖x‖,
        ‖ε‖ = ‖f − Wᵀφ‖, ‖f‖, η(‖x‖), Δ̂ᵀΨ, λ_min(M⁻¹), ‖I − M⁻¹‖_F, ‖W̃‖, ‖Δ̃‖.

    Notes
    -----
    Theorem 1: (15) = −½xᵀQx + xᵀPB(W̃ᵀφ + ε) + xᵀPB(I − M⁻¹)Ŵᵀφ + xᵀPBM⁻¹u_c +
    tr(W̃ᵀF⁻¹W̃̇), (16) = −½xᵀQx + κtr(W̃ᵀŴ) + ‖x‖‖PB‖ε_N + νc₀,
    (17) = −½(λ_min(Q) − γ)‖x‖² − ½κ‖W̃‖² + δ. Theorem 2 (V of (28), W of the certificate):
    (15) gains −Δ̃ᵀΓ⁻¹Δ̂̇, (16) = −½xᵀQx + κ₁tr(W̃ᵀŴ) + κ₂Δ̃ᵀΔ̂ + ν and
    (17) = −½λ_min(Q)‖x‖² − ½κ₁‖W̃‖² − ½κ₂‖Δ̃‖² + δ₂. W̃̇ = −Ŵ̇ and Δ̂̇ come from ``fn.rhs``,
    u_c, f̂, f, φ from ``fn.outputs``, so a broken closed loop shows up in the chain.
    """
    key = (id(fn.rhs), _cert_key(certificate), _digest(design.constants()), rtol, atol)
    with _CACHE_LOCK:
        if key in _FUNCTION_CACHE:
            return _FUNCTION_CACHE[key][1]
    thm2 = certificate.theorem == "thm2"
    n = fn.neurons
    k = ca.DM(design.constants())
    t, s = ca.SX.sym("t"), ca.SX.sym("s", fn.state_size)
    p, d = ca.SX.sym("p", len(PARAM_NAMES)), ca.SX.sym("d", 2)
    names = fn.outputs.name_out()
    out = dict(zip(names, fn.outputs(t, s, p, d, k), strict=True))
    ds = fn.rhs(t, s, p, d, k)
    q = s[0:2]
    W_hat = ca.reshape(s[4:4 + 2 * n], n, 2)
    dW_hat = ca.reshape(ds[4:4 + 2 * n], n, 2)
    x = ca.vertcat(out["e"], out["de"])
    P = ca.DM(certificate.P)
    Q = ca.DM(certificate.Q)
    F_inv = ca.DM(np.linalg.inv(certificate.F))
    W = ca.DM(certificate.W)
    b = (P @ x)[2:4]                                   # Bᵀ P x
    W_tilde = W - W_hat
    phi, f, f_hat, u_c = out["phi"], out["f"], out["f_hat"], out["u_c"]
    eps = f - W.T @ phi
    M_inv = model_functions().M_inv(q, p)
    eye = ca.DM.eye(2)
    V = 0.5 * ca.dot(x, P @ x) + 0.5 * ca.trace(W_tilde.T @ F_inv @ W_tilde)
    x_norm = ca.norm_2(x)
    term_Q = -0.5 * ca.dot(x, Q @ x)
    term_f = ca.dot(b, W_tilde.T @ phi + eps)
    term_I = ca.dot(b, (eye - M_inv) @ f_hat)
    term_uc = ca.dot(b, M_inv @ u_c)
    term_W = ca.trace(W_tilde.T @ F_inv @ (-dW_hat))
    term_Delta = ca.SX(0)
    eta = ca.SX(0)
    psi = ca.SX(0)
    Delta_tilde_norm = ca.SX(0)
    if thm2:
        Gamma_inv = ca.DM(np.linalg.inv(certificate.Gamma))
        Delta = ca.DM(certificate.Delta)
        Delta_hat = s[4 + 2 * n:]
        dDelta_hat = ds[4 + 2 * n:]
        Delta_tilde = Delta - Delta_hat
        V = V + 0.5 * ca.dot(Delta_tilde, Gamma_inv @ Delta_tilde)
        term_Delta = -ca.dot(Delta_tilde, Gamma_inv @ dDelta_hat)
        eta_c = certificate.eta
        eta = eta_c[0] + eta_c[1] * x_norm + eta_c[2] * x_norm**2
        Psi = ca.vertcat(1, x_norm, x_norm**2, ca.norm_2(phi), ca.norm_2(f_hat))
        psi = ca.dot(Delta_hat, Psi)
        Delta_tilde_norm = ca.norm_2(Delta_tilde)
        trace_term = certificate.kappa1 * ca.trace(W_tilde.T @ W_hat)
        delta_term = certificate.kappa2 * ca.dot(Delta_tilde, Delta_hat)
        e16_terms = [term_Q, trace_term, delta_term, ca.SX(certificate.nu)]
        b_norm = ca.norm_2(b)
        steps = [([ca.dot(b, W_tilde.T @ phi), term_W], [trace_term]),
                 ([term_Delta], [-b_norm * ca.dot(Delta_tilde, Psi), delta_term]),
                 ([ca.dot(b, eps), term_I], [b_norm * ca.dot(Delta, Psi)]),
                 ([b_norm * psi, term_uc], [ca.SX(certificate.nu)])]
        e17_terms = [-0.5 * certificate.lam_min_Q * x_norm**2,
                     -0.5 * certificate.kappa1 * ca.sumsqr(W_tilde),
                     -0.5 * certificate.kappa2 * ca.sumsqr(Delta_tilde),
                     ca.SX(certificate.delta)]
    else:
        trace_term = certificate.kappa * ca.trace(W_tilde.T @ W_hat)
        e16_terms = [term_Q, trace_term,
                     x_norm * certificate.PB_norm * certificate.eps_N,
                     ca.SX(certificate.nu * certificate.c0)]
        e17_terms = [-0.5 * (certificate.lam_min_Q - certificate.gamma) * x_norm**2,
                     -0.5 * certificate.kappa * ca.sumsqr(W_tilde), ca.SX(certificate.delta)]
        steps = [([ca.dot(b, W_tilde.T @ phi), term_W], [trace_term]),
                 ([ca.dot(b, eps)], [e16_terms[2]]),
                 ([term_I, term_uc], [e16_terms[3]]),
                 ([ca.SX(0)], [ca.SX(0)])]
    ts = ca.vertcat(t, s)
    Vdot = ca.jtimes(V, ts, ca.vertcat(1, ds))
    grad = ca.gradient(V, s)
    V_noise = GLOBAL_ERROR_FACTOR * ca.dot(ca.fabs(grad), rtol * ca.fabs(s) + atol)
    e15_terms = [term_Q, term_f, term_I, term_uc, term_W, term_Delta]
    e19_terms = [-certificate.lam * V, ca.SX(certificate.delta)]

    def total(terms):
        return sum(terms[1:], terms[0])

    def magnitude(*groups):
        return sum((ca.fabs(term) for group in groups for term in group), ca.SX(0))

    e15, e16, e17, e19 = (total(g) for g in (e15_terms, e16_terms, e17_terms, e19_terms))
    a, c, bb = M_inv[0, 0], M_inv[1, 1], M_inv[0, 1]
    lam_min_M_inv = 0.5 * (a + c) - ca.sqrt(0.25 * (a - c) ** 2 + bb**2)
    values = {
        "V": V, "Vdot": Vdot, "V_noise": V_noise, "term_Q": term_Q, "term_f": term_f,
        "term_I": term_I, "term_uc": term_uc, "term_W": term_W, "term_Delta": term_Delta,
        "e15": e15, "e16": e16, "e17": e17, "e19": e19,
        "scale15": ca.fabs(Vdot) + magnitude(e15_terms),
        "scale16": magnitude(e15_terms, e16_terms),
        "scale17": magnitude(e16_terms, e17_terms),
        "scale19": magnitude(e17_terms, e19_terms),
        "x_norm": x_norm, "eps_norm": ca.norm_2(eps), "f_norm": ca.norm_2(f), "eta": eta,
        "psi": psi, "lam_min_M_inv": lam_min_M_inv,
        "frob_I_M_inv": ca.norm_fro(eye - M_inv), "W_tilde_norm": ca.norm_fro(W_tilde),
        "Delta_tilde_norm": Delta_tilde_norm,
    }
    for i, (lhs_terms, rhs_terms) in enumerate(steps):
        values[f"step{i}_lhs"] = total(lhs_terms)
        values[f"step{i}_rhs"] = total(rhs_terms)
        values[f"step{i}_scale"] = magnitude(lhs_terms, rhs_terms)
    result = ca.Function(f"flnn_verify_chain_{certificate.theorem}", [t, s, p, d],
                         [values[name] for name in _OUTPUTS], ["t", "s", "p", "d"],
                         list(_OUTPUTS))
    with _CACHE_LOCK:
        if len(_FUNCTION_CACHE) > 256:
            _FUNCTION_CACHE.clear()
        _FUNCTION_CACHE[key] = (fn.rhs, result)
    return result


def _evaluate_chain(chain: ca.Function, run: RunData) -> dict:
    n = run.t.size
    mapped = chain.map("flnn_verify_chain_map", "serial", n, [2, 3], [])
    values = mapped(run.t.reshape(1, -1), run.s, run.spec.p, run.spec.d)
    return {name: np.array(v).ravel() for name, v in zip(_OUTPUTS, values, strict=True)}


def _at(chain: ca.Function, run: RunData, i: int) -> dict:
    values = chain(run.t[i], run.s[:, i], run.spec.p, run.spec.d)
    return {name: float(v) for name, v in zip(_OUTPUTS, values, strict=True)}


def _state(run: RunData, x: np.ndarray, i: int, neurons: int, controller: str) -> dict:
    parts = unpack_state(run.s[:, i], controller, neurons)
    out = {"t": float(run.t[i]), "x": [float(v) for v in x[:, i]],
           "W_hat_norm": float(np.linalg.norm(parts["W_hat"]))}
    if "Delta_hat" in parts:
        out["Delta_hat"] = [float(v) for v in parts["Delta_hat"]]
    return out


# --------------------------------------------------------------------------- checks
def _inequality(check_id: str, lhs: np.ndarray, rhs: np.ndarray, scale: np.ndarray,
                run: RunData, x: np.ndarray, chain, lhs_key: str, rhs_key: str,
                neurons: int, controller: str, what: str, *, tol: np.ndarray | None = None,
                decisive: tuple | None = None, skip_first: bool = False) -> CheckResult:
    """A sampled lhs <= rhs (with rounding slack), optionally combined with a proof part.

    The worst sample is the one of smallest relative margin (rhs − lhs)/scale; with
    ``skip_first`` it is searched from t > 0 (where the check is an equality at t = 0).
    ``lhs_key``/``rhs_key`` name the chain output of each side, or are callables
    ``(values at one sample, index) -> side``: a violation is re-evaluated with them at the
    counterexample alone.
    """
    slack = ROUNDING_RTOL * scale if tol is None else tol
    margin = rhs - lhs
    rel = margin / np.maximum(scale, np.finfo(float).tiny)
    start = 1 if skip_first and rel.size > 1 else 0
    i = start + int(np.argmin(rel[start:]))
    ok = bool(np.all(margin >= -slack))
    worst = {"margin": float(margin[i]), "relative_margin": float(rel[i]),
             "lhs": float(lhs[i]), "rhs": float(rhs[i]),
             **_state(run, x, i, neurons, controller)}
    status = SAMPLED if ok else VIOLATED
    if not ok:
        j = int(np.argmin(margin + slack))
        again = _at(chain, run, j)

        def side(key):
            return float(key(again, j)) if callable(key) else again[key]

        worst = {"margin": float(margin[j]), "relative_margin": float(rel[j]),
                 "lhs": float(lhs[j]), "rhs": float(rhs[j]),
                 **_state(run, x, j, neurons, controller),
                 "re_evaluated": {"lhs": side(lhs_key), "rhs": side(rhs_key)}}
    parts = [(what, status, False)]
    if decisive is not None:
        parts.append(decisive)
    combined = combine(parts)
    if combined == VIOLATED and status == VIOLATED:
        detail = (f"{what}: violated at t = {worst['t']:.4f} s: lhs = {worst['lhs']:.6g} > "
                  f"rhs = {worst['rhs']:.6g}")
    elif combined == VIOLATED:
        detail = f"{decisive[0]}: violated"
    else:
        detail = (f"{what}: at all {lhs.size} samples, smallest relative margin "
                  f"{worst['relative_margin']:.3g} at t = {worst['t']:.3f} s")
        if combined == PROVED:
            detail = f"{decisive[0]}: proved; also {_sample_text(lhs.size, worst)}"
    return CheckResult(id=check_id, status=combined, detail=detail, worst=worst,
                       samples=int(lhs.size),
                       parts=tuple({"what": p[0], "status": p[1], "decisive": p[2]}
                                   for p in parts))


def _sample_text(samples: int, worst: dict) -> str:
    return (f"held at all {samples} samples, smallest relative margin "
            f"{worst['relative_margin']:.3g} at t = {worst['t']:.3f} s")


def _link_with_steps(values: dict, run: RunData, x: np.ndarray, chain, neurons: int,
                     controller: str, theorem: str) -> CheckResult:
    """(15) <= (16) as a whole and step by step (:data:`STEPS`); the first failing step is named."""
    whole = _inequality("chain.15_16", values["e15"], values["e16"], values["scale16"], run, x,
                        chain, "e15", "e16", neurons, controller, "(15) <= (16) at the samples")
    parts = [(p["what"], p["status"], p["decisive"]) for p in whole.parts]
    failed = None
    worst_step = None
    for i, (name, kind) in enumerate(STEPS[theorem]):
        lhs, rhs, scale = (values[f"step{i}_{k}"] for k in ("lhs", "rhs", "scale"))
        if kind == "eq":
            allowed = ROUNDING_RTOL * scale
            res = _inequality("chain.15_16", np.abs(lhs - rhs), allowed, allowed, run, x, chain,
                              lambda a, j, i=i: abs(a[f"step{i}_lhs"] - a[f"step{i}_rhs"]),
                              lambda a, j, i=i: ROUNDING_RTOL * a[f"step{i}_scale"], neurons,
                              controller, name, tol=np.zeros_like(lhs))
            if res.status == VIOLATED:
                j = int(round((res.worst["t"] - run.t[0]) / (run.t[1] - run.t[0])))
                res = replace(res, worst={**res.worst, "left_side": float(lhs[j]),
                                          "right_side": float(rhs[j])},
                              detail=f"step '{name}' fails at t = {run.t[j]:.4f} s, "
                                     f"x = {np.round(x[:, j], 6).tolist()}: left side "
                                     f"{lhs[j]:.6g}, right side {rhs[j]:.6g}")
        else:
            res = _inequality("chain.15_16", lhs, rhs, scale, run, x, chain, f"step{i}_lhs",
                              f"step{i}_rhs", neurons, controller, name)
            if res.status == VIOLATED:
                res = replace(res, detail=f"step '{name}' fails: " + res.detail.split(": ", 1)[1])
        parts.append((name, res.status, False))
        if res.status == VIOLATED and failed is None:
            failed = res
        if worst_step is None or res.worst["relative_margin"] < worst_step.worst["relative_margin"]:
            worst_step = res
    status = combine(parts)
    parts_dicts = tuple({"what": p[0], "status": p[1], "decisive": p[2]} for p in parts)
    if whole.status == VIOLATED:
        detail = whole.detail + ("; " + failed.detail if failed is not None else "")
        return replace(whole, status=status, detail=detail, parts=parts_dicts)
    if failed is not None:
        return replace(failed, status=status, parts=parts_dicts,
                       worst={**failed.worst, "whole_link": whole.worst})
    return replace(whole, status=status, parts=parts_dicts,
                   detail=whole.detail + f"; each of its {len(STEPS[theorem])} steps too")


LEMMAS = {
    "thm1": {"chain.16_17": ("lyapunov.trace_identity", "lyapunov.young",
                             "lyapunov.eq16_to_eq17"),
             "chain.17_19": ("lyapunov.eq17_to_eq19",),
             "assumption.Delta_hat_Psi": ()},
    "thm2": {"chain.16_17": ("lyapunov.trace_identity", "lyapunov.thm2_delta_identity",
                             "lyapunov.thm2_chain"),
             "chain.17_19": ("lyapunov.thm2_eq19",),
             "assumption.Delta_hat_Psi": ("lyapunov.thm2_invariance",)},
}
"""The symbolic lemmas of :mod:`flnn_sym.lyapunov` behind each state-independent link; a
link is proved when its lemmas are and its numeric conditions hold exactly."""


@functools.lru_cache(maxsize=2)
def _lemma_results(theorem: str) -> dict:
    from .lyapunov import check_theorem1, check_theorem2

    checks = check_theorem1() if theorem == "thm1" else check_theorem2()
    if theorem == "thm2":            # Theorem 2 reuses Theorem 1's trace identity
        checks = [*checks, *(c for c in check_theorem1() if c.id == "lyapunov.trace_identity")]
    return {c.id: c for c in checks}


def _with_lemmas(result: CheckResult, ids: tuple, theorem: str | None = None) -> CheckResult:
    """Add the symbolic lemmas behind a link to its (exact, numeric) proof part."""
    if not ids:
        return result
    theorem = theorem or ("thm2" if any(i.startswith("lyapunov.thm2") for i in ids)
                          else "thm1")
    lemmas = _lemma_results(theorem)
    failed = [i for i in ids if i not in lemmas or not lemmas[i].passed]
    part = {"what": "lemmas " + ", ".join(ids) + " (symbolic, flnn_sym.lyapunov)",
            "status": VIOLATED if failed else PROVED, "decisive": True}
    if failed:
        return replace(result, status=VIOLATED, parts=result.parts + (part,),
                       detail=f"the symbolic lemma(s) {', '.join(failed)} do not hold; "
                              + result.detail)
    return replace(result, parts=result.parts + (part,),
                   detail=result.detail + f"; lemmas {', '.join(ids)} proved symbolically")


def _box_corner_point(direction: np.ndarray, box: np.ndarray) -> np.ndarray:
    """The multiple of ``direction`` that touches the x-box (a counterexample inside S)."""
    direction = direction / np.linalg.norm(direction)
    return direction * float(np.min(box / np.maximum(np.abs(direction), 1e-300)))


def static_checks(certificate, *, scenario: Scenario, design: ControllerDesign,
                  samples: SampleSet) -> dict[str, CheckResult]:
    """The checks of a certificate that do not depend on a trajectory.

    Parameters
    ----------
    certificate : Theorem1Certificate or Theorem2Certificate
        The claimed constants.
    scenario : Scenario
        Supplies the x-box and the uncertainty box.
    design : ControllerDesign
        The controller (its gains, c₀, m).
    samples : SampleSet
        The samples of S on which ε_N (η) was established.

    Returns
    -------
    dict of str to CheckResult
        ``chain.eq15`` (AᵀP + PA = −Q for the controller's P), ``chain.16_17`` (Q − λ_min(Q)I
        ≻ 0, exact), ``chain.17_19`` (the eigenvalue conditions behind λ, exact),
        ``assumption.eps_N`` or ``assumption.eta`` on S, ``assumption.lam_min_Q``,
        ``assumption.c0`` and ``assumption.m`` (interval certificates), each a part that
        :func:`run_checks` merges with the samples along a run.

    Notes
    -----
    (17) → (19) holds for every state iff (λ_min(Q) − γ)I − λP ⪰ 0 and κI − λF⁻¹ ⪰ 0 (Theorem
    2: λ_min(Q)I − λP, κ₁I − λF⁻¹, κ₂I − λΓ⁻¹); κI − λF⁻¹ ≻ 0 is tested as κF − λI ≻ 0. A
    failing condition gives a counterexample state on the boundary of the x-box (W̃ = 0),
    where both sides are re-evaluated.
    """
    out: dict[str, CheckResult] = {}
    thm2 = certificate.theorem == "thm2"
    box = np.array(scenario.verify.x_box)
    A, _ = state_matrices(replace(scenario.gains, kp=design.kp, kv=design.kv))
    P, Q = certificate.P, certificate.Q
    R = A.T @ P + P @ A + Q
    rel = float(np.linalg.norm(R) / np.linalg.norm(Q))
    if rel <= LYAP_CONSISTENCY_RTOL:
        out["chain.eq15"] = CheckResult(
            "chain.eq15", SAMPLED, f"AᵀP + PA + Q = 0 to {rel:.1e} (relative)",
            parts=({"what": "AᵀP + PA = −Q", "status": SAMPLED, "decisive": False},))
    else:
        w, v = np.linalg.eigh(0.5 * (R + R.T))
        j = int(np.argmax(np.abs(w)))
        xc = _box_corner_point(v[:, j], box)
        lhs = 0.5 * float(xc @ (A.T @ P + P @ A) @ xc)      # the true −½xᵀQ_P x term
        rhs = -0.5 * float(xc @ Q @ xc)
        out["chain.eq15"] = CheckResult(
            "chain.eq15", VIOLATED,
            f"the controller's P does not solve AᵀP + PA = −Q of the bound "
            f"(‖AᵀP + PA + Q‖/‖Q‖ = {rel:.3g}); at x = {np.round(xc, 6).tolist()}: "
            f"½xᵀ(AᵀP + PA)x = {lhs:.6g} but −½xᵀQx = {rhs:.6g}",
            worst={"margin": -abs(lhs - rhs), "relative_margin": -rel,
                   "x": [float(v) for v in xc], "lhs": lhs, "rhs": rhs,
                   "re_evaluated": {"lhs": lhs, "rhs": rhs}},
            parts=({"what": "AᵀP + PA = −Q", "status": VIOLATED, "decisive": True},))
    lam_min_Q = certificate.lam_min_Q
    Qf = [[Fraction(float(v)) for v in row] for row in Q]
    shifted = [[Qf[i][j] - (Fraction(lam_min_Q) if i == j else 0) for j in range(4)]
               for i in range(4)]
    if exact_positive_definite(shifted):
        out["chain.16_17"] = CheckResult(
            "chain.16_17", PROVED,
            f"Q − {lam_min_Q:.12g}·I ≻ 0 (exact rational LDLᵀ)",
            parts=({"what": "Q ⪰ λ_min(Q) I, exact", "status": PROVED, "decisive": True},))
    else:
        w, v = np.linalg.eigh(Q)
        xc = _box_corner_point(v[:, 0], box)
        lhs, rhs = -0.5 * float(xc @ Q @ xc), -0.5 * lam_min_Q * float(xc @ xc)
        out["chain.16_17"] = CheckResult(
            "chain.16_17", VIOLATED,
            f"λ_min(Q) = {lam_min_Q:.12g} exceeds the smallest eigenvalue of Q: at "
            f"x = {np.round(xc, 6).tolist()}, −½xᵀQx = {lhs:.6g} > −½λ_min(Q)‖x‖² = {rhs:.6g}",
            worst={"margin": rhs - lhs, "x": [float(v) for v in xc], "lhs": lhs, "rhs": rhs,
                   "re_evaluated": {"lhs": lhs, "rhs": rhs}},
            parts=({"what": "Q ⪰ λ_min(Q) I, exact", "status": VIOLATED, "decisive": True},))
    lam = certificate.lam
    x_coef = lam_min_Q if thm2 else lam_min_Q - certificate.gamma
    conditions = [("(λ_min(Q) − γ)I − λP ≻ 0" if not thm2 else "λ_min(Q)I − λP ≻ 0",
                   [[(Fraction(x_coef) if i == j else 0) - Fraction(lam) * Fraction(float(P[i, j]))
                     for j in range(4)] for i in range(4)], "x")]
    kappa = certificate.kappa1 if thm2 else certificate.kappa
    Ff = [[Fraction(float(v)) for v in row] for row in certificate.F]
    conditions.append(("κF − λI ≻ 0 (κI ⪰ λF⁻¹)",
                       [[Fraction(kappa) * Ff[i][j] - (Fraction(lam) if i == j else 0)
                         for j in range(len(Ff))] for i in range(len(Ff))], "W"))
    if thm2:
        Gf = [[Fraction(float(v)) for v in row] for row in certificate.Gamma]
        conditions.append(("κ₂Γ − λI ≻ 0 (κ₂I ⪰ λΓ⁻¹)",
                           [[Fraction(certificate.kappa2) * Gf[i][j]
                             - (Fraction(lam) if i == j else 0) for j in range(len(Gf))]
                            for i in range(len(Gf))], "Delta"))
    failed = [c for c in conditions if not exact_positive_definite(c[1])]
    if not failed:
        out["chain.17_19"] = CheckResult(
            "chain.17_19", PROVED,
            "; ".join(c[0] for c in conditions) + f" for λ = {lam:.12g} (exact rational LDLᵀ)",
            parts=({"what": "eigenvalue conditions of λ, exact", "status": PROVED,
                    "decisive": True},))
    else:
        name, _, kind = failed[0]
        if kind == "x":
            w, v = np.linalg.eigh(P)
            xc = _box_corner_point(v[:, -1], box)
            lhs = -0.5 * x_coef * float(xc @ xc) + certificate.delta
            rhs = -lam * 0.5 * float(xc @ P @ xc) + certificate.delta
            where = f"x = {np.round(xc, 6).tolist()}, W̃ = 0" + (", Δ̃ = 0" if thm2 else "")
        else:
            lhs = rhs = 0.0
            xc = np.zeros(4)
            where = "x = 0 and W̃ (Δ̃) along the top eigenvector of F⁻¹ (Γ⁻¹)"
        out["chain.17_19"] = CheckResult(
            "chain.17_19", VIOLATED,
            f"{name} fails for λ = {lam:.12g}: at {where}, (17) = {lhs:.6g} > "
            f"−λV + δ = {rhs:.6g}",
            worst={"margin": rhs - lhs, "x": [float(v) for v in xc], "lhs": lhs, "rhs": rhs,
                   "re_evaluated": {"lhs": lhs, "rhs": rhs}},
            parts=({"what": name, "status": VIOLATED, "decisive": True},))
    for cid in ("chain.16_17", "chain.17_19"):
        out[cid] = _with_lemmas(out[cid], LEMMAS[certificate.theorem][cid])
    # the assumption on S
    if thm2:
        norm_f = np.sqrt(np.sum(samples.f**2, axis=1))           # (C, K)
        r = np.sqrt(np.sum(samples.x**2, axis=0))
        eta = certificate.eta[0] + certificate.eta[1] * r + certificate.eta[2] * r**2
        excess = norm_f - eta[None]
        c, kk = np.unravel_index(int(np.argmax(excess)), excess.shape)
        cid, claim = "assumption.eta", "η"
        bound_value, attained = float(eta[kk]), float(norm_f[c, kk])
    else:
        res = samples.residuals(certificate.W)
        c, kk = np.unravel_index(int(np.argmax(res)), res.shape)
        cid, claim = "assumption.eps_N", "ε_N"
        bound_value, attained = certificate.eps_N, float(res[c, kk])
    where = samples.describe(c, kk, attained)
    if attained <= bound_value:
        out[cid] = CheckResult(
            cid, SAMPLED, f"on S: {claim} = {bound_value:.8g} >= the maximum "
                          f"{attained:.8g} over {samples.counts()['total']} samples",
            worst={"margin": bound_value - attained, "lhs": attained, "rhs": bound_value,
                   "where": where},
            samples=samples.counts()["total"],
            parts=({"what": f"{claim} on the samples of S", "status": SAMPLED,
                    "decisive": False},))
    else:
        fn = model_error_function(scenario.flnn, scenario.trajectory)
        f_again, phi_again = fn(where["t"], samples.x[:, kk], samples.p[:, kk],
                                samples.d_corners[c], design.constants())
        f_again, phi_again = np.array(f_again).ravel(), np.array(phi_again).ravel()
        again = (float(np.linalg.norm(f_again - certificate.W.T @ phi_again)) if not thm2
                 else float(np.linalg.norm(f_again)))
        out[cid] = CheckResult(
            cid, VIOLATED,
            f"on S: the residual {attained:.8g} exceeds {claim} = {bound_value:.8g} at t = "
            f"{where['t']:.4f} s, e = {np.round(where['e'], 6).tolist()}, "
            f"ė = {np.round(where['de'], 6).tolist()}, d = {where['d']}",
            worst={"margin": bound_value - attained, "lhs": attained, "rhs": bound_value,
                   "where": where, "re_evaluated": {"lhs": again, "rhs": bound_value}},
            samples=samples.counts()["total"],
            parts=({"what": f"{claim} on the samples of S", "status": VIOLATED,
                    "decisive": False},))
    # λ_min(Q) > γ
    gamma = 0.0 if thm2 else certificate.gamma
    shifted = [[Qf[i][j] - (Fraction(gamma) if i == j else 0) for j in range(4)]
               for i in range(4)]
    ok = exact_positive_definite(shifted)
    out["assumption.lam_min_Q"] = CheckResult(
        "assumption.lam_min_Q", PROVED if ok else VIOLATED,
        f"Q − {gamma:g}·I ≻ 0 (exact): λ_min(Q) >= {lam_min_Q:.12g} > γ = {gamma:g}" if ok else
        f"λ_min(Q) <= γ = {gamma:g}: the theorem does not apply",
        parts=({"what": "Q − γI ≻ 0, exact", "status": PROVED if ok else VIOLATED,
                "decisive": True},))
    # c₀ and m: interval certificates over the box
    bounds = inertia_bounds(scenario.uncertainty)
    for cid, ok, text in (
            ("assumption.c0", certificate.c0 >= bounds.c0 and bounds.frobenius_sq.converged,
             f"c₀ = {certificate.c0:.12g} >= the certified max ‖I − M⁻¹‖_F = {bounds.c0:.12g}"
             f" over the uncertainty box and all q₂ (interval arithmetic)"),
            ("assumption.m", certificate.m <= bounds.m and bounds.lam_max_M.converged,
             f"m = {certificate.m:.12g} <= the certified min λ_min(M⁻¹) = {bounds.m:.12g} "
             f"over the uncertainty box and all q₂ (interval arithmetic)")):
        out[cid] = CheckResult(
            cid, PROVED if ok else SAMPLED,
            text if ok else f"NOT covered by the interval certificate: {text.split(' over')[0]} "
                            f"is false; checked at the samples only",
            parts=({"what": "interval certificate over the box (for arms in the box)",
                    "status": PROVED if ok else INCONCLUSIVE, "decisive": ok},))
    return out


def _limsup_window(t: np.ndarray, t_final: float) -> np.ndarray:
    return t >= LATE_FRACTION * t_final


def _fd_tolerance(V, Vdot, noise, h, c):
    """Central difference at index c, its tolerance and the exact V̇ there."""
    fd = (V[c + 1] - V[c - 1]) / (2 * h)
    second = [abs(Vdot[j + 1] - 2 * Vdot[j] + Vdot[j - 1]) / 6
              for j in (c - 1, c, c + 1) if 1 <= j <= len(V) - 2]
    tol = (FD_SAFETY * max(second) + (noise[c + 1] + noise[c - 1]) / (2 * h)
           + 1e-13 * (abs(V[c + 1]) + abs(V[c - 1])) / (2 * h))
    return fd, tol, Vdot[c]


def _fd_refined(*, fn: ControllerFunctions, design: ControllerDesign, scenario: Scenario,
                chain: ca.Function, run: RunData, k: int) -> dict:
    """Redo the finite-difference check at sample k on a finer dense-output grid."""
    sim = scenario.simulation
    info = {}
    for level in (1, 2):
        factor = FD_REFINE**level
        hf = sim.dt / factor
        integ = _integrator(fn, design.constants(), run.spec.p, run.spec.d, hf, 2 * factor,
                            sim.rtol, sim.atol)
        try:
            xf = np.array(integ(x0=run.s[:, k - 1], p=float(run.t[k - 1]))["xf"])
        except RuntimeError:
            return {**info, "passed": False, "level": level, "reason": "CVODES failed"}
        fine = RunData(spec=run.spec, t=run.t[k - 1] + hf * np.arange(2 * factor + 1),
                       s=np.hstack([run.s[:, k - 1:k], xf]))
        values = _evaluate_chain(chain, fine)
        fd, tol, vdot = _fd_tolerance(values["V"], values["Vdot"], values["V_noise"], hf,
                                      factor)
        info = {"passed": bool(abs(fd - vdot) <= tol), "level": level, "h": hf, "fd": fd,
                "Vdot": vdot, "difference": abs(fd - vdot), "tolerance": tol}
        if info["passed"]:
            return info
    return info


def run_checks(certificate, *, run: RunData, chain: ca.Function, scenario: Scenario,
               static: dict[str, CheckResult], neurons: int, controller: str,
               series: bool = False, fn: ControllerFunctions | None = None,
               design: ControllerDesign | None = None) -> tuple[list[CheckResult], dict]:
    """Every check of one run against one certificate, merged with the static parts.

    Parameters
    ----------
    certificate : Theorem1Certificate or Theorem2Certificate
        The claimed constants.
    run : RunData
        The trajectory.
    chain : casadi.Function
        :func:`chain_function` of the closed loop that produced ``run``.
    scenario : Scenario
        S, the horizon, the tolerances.
    static : dict of str to CheckResult
        :func:`static_checks` of the certificate.
    neurons : int
        N.
    controller : str
        ``thm1`` or ``thm2``.
    series : bool
        Also return the time series for the figures.
    fn : ControllerFunctions or None
        The closed loop that produced ``run``; with ``design``, lets check 1 refine the grid
        where the 10 ms samples under-resolve V (:data:`FD_REFINE`).
    design : ControllerDesign or None
        Its constants.

    Returns
    -------
    checks : list of CheckResult
        In the order of :data:`CHECK_TITLES`.
    numbers : dict
        ``limsup_x`` (observed, t >= t_final/2), ``tightness_ratio`` (x_bound / limsup_x),
        ``entry_observed``, ``entry_predicted``, ``V0``, ``closure``, and ``series`` if asked.

    Notes
    -----
    The finite-difference tolerance at sample k is FD_SAFETY · max over k−1, k, k+1 of
    |V̇_{k+1} − 2V̇_k + V̇_{k−1}|/6 (the (h²/6)V‴ truncation estimate) plus the integration
    error of the two samples of V (Σ|∂V/∂s_i|(rtol|s_i| + atol), from the dense output that
    CVODES keeps to rtol), divided by 2h.
    """
    thm2 = certificate.theorem == "thm2"
    values = _evaluate_chain(chain, run)
    x = _x_of(controller_functions(controller, scenario.flnn, scenario.trajectory), scenario,
              run.t, run.s)
    sim = scenario.simulation
    h = sim.dt
    checks: dict[str, CheckResult] = {}
    V, Vdot, noise = values["V"], values["Vdot"], values["V_noise"]
    # 1. exact V̇ against the central difference
    if V.size >= 5:
        fd = (V[2:] - V[:-2]) / (2 * h)
        second = np.abs(Vdot[2:] - 2 * Vdot[1:-1] + Vdot[:-2]) / 6
        trunc = np.maximum.reduce([np.r_[second[0], second[:-1]], second,
                                   np.r_[second[1:], second[-1]]])
        rounding = 1e-13 * (np.abs(V[2:]) + np.abs(V[:-2])) / (2 * h)
        tol = FD_SAFETY * trunc + (noise[2:] + noise[:-2]) / (2 * h) + rounding
        diff = np.abs(fd - Vdot[1:-1])
        refined = []
        if fn is not None and design is not None:
            candidates = np.flatnonzero(diff > tol)
            candidates = candidates[np.argsort(-(diff[candidates] / tol[candidates]))]
            for i in candidates[:FD_REFINE_MAX]:
                info = _fd_refined(fn=fn, design=design, scenario=scenario, chain=chain,
                                   run=run, k=int(i) + 1)
                refined.append({"t": float(run.t[i + 1]), **info})
                if not info["passed"]:  # not under-resolution: the data are inconsistent
                    break
                diff[i], tol[i] = info["difference"], info["tolerance"]
        margin = tol - diff
        rel = margin / np.maximum(tol, np.finfo(float).tiny)
        i = int(np.argmin(rel))
        k = i + 1
        worst = {"margin": float(margin[i]), "relative_margin": float(rel[i]),
                 "lhs": float(diff[i]), "rhs": float(tol[i]), "fd": float(fd[i]),
                 "Vdot": float(Vdot[k]), **_state(run, x, k, neurons, controller)}
        ok = bool(np.all(margin >= 0))
        if refined:
            worst["refined"] = refined
        if not ok:
            before, here, after = _at(chain, run, k - 1), _at(chain, run, k), _at(chain, run,
                                                                                k + 1)
            worst["re_evaluated"] = {"fd": (after["V"] - before["V"]) / (2 * h),
                                     "Vdot": here["Vdot"]}
            detail = (f"at t = {worst['t']:.4f} s the central difference of V is "
                      f"{worst['fd']:.8g} but the exact V̇ is {worst['Vdot']:.8g} (|difference| "
                      f"{worst['lhs']:.3g} > tolerance {worst['rhs']:.3g})")
        else:
            detail = (f"|FD − V̇| within the truncation-error tolerance at all {fd.size} interior "
                      f"samples; largest use of the tolerance {1 - worst['relative_margin']:.3g}"
                      f" at t = {worst['t']:.3f} s")
            if refined:
                detail += (f" ({len(refined)} under-resolved sample(s) checked on a finer grid "
                           f"of {min(r['h'] for r in refined) * 1e3:.3g} ms)")
        checks["vdot_fd"] = CheckResult("vdot_fd", SAMPLED if ok else VIOLATED, detail, worst,
                                        samples=int(fd.size))
    else:
        checks["vdot_fd"] = CheckResult("vdot_fd", INCONCLUSIVE,
                                        "fewer than 5 samples: no central difference")
    # 2. the chain, link by link
    diff = values["Vdot"] - values["e15"]
    allowed = ROUNDING_RTOL * values["scale15"]
    st = static["chain.eq15"]
    eq = _inequality("chain.eq15", np.abs(diff), allowed, allowed, run, x, chain,
                     lambda a, j: abs(a["Vdot"] - a["e15"]),
                     lambda a, j: ROUNDING_RTOL * a["scale15"], neurons, controller,
                     "|V̇ − (15)| <= rounding slack at the samples", tol=np.zeros_like(diff),
                     decisive=(st.parts[0]["what"], st.status, st.parts[0]["decisive"]))
    if st.status == VIOLATED and eq.status == VIOLATED and "violated at t" not in eq.detail:
        eq = replace(eq, detail=st.detail)
    elif st.status == VIOLATED:
        eq = replace(eq, detail=eq.detail + "; " + st.detail)
    if eq.status != VIOLATED:
        residual = float(np.max(np.abs(diff) / np.maximum(values["scale15"], 1e-300)))
        eq = replace(eq, detail=f"|V̇ − (15)| <= {ROUNDING_RTOL:g} × the magnitude of its terms "
                                f"at all {diff.size} samples (largest relative residual "
                                f"{residual:.2g}); {st.detail}")
    checks["chain.eq15"] = eq
    checks["chain.15_16"] = _link_with_steps(values, run, x, chain, neurons, controller,
                                             certificate.theorem)
    for cid, lhs_key, rhs_key, scale_key in (("chain.16_17", "e16", "e17", "scale17"),
                                             ("chain.17_19", "e17", "e19", "scale19")):
        st = static[cid]
        res = _inequality(cid, values[lhs_key], values[rhs_key], values[scale_key], run, x,
                          chain, lhs_key, rhs_key, neurons, controller,
                          f"({lhs_key[1:]}) <= ({rhs_key[1:]}) at the samples",
                          decisive=(st.parts[0]["what"], st.status, st.parts[0]["decisive"]))
        if st.status == VIOLATED:
            res = replace(res, detail=st.detail, worst={**res.worst, "universal": st.worst})
        elif st.status == PROVED:
            res = replace(res, detail=f"{st.detail}; {_sample_text(res.samples, res.worst)}")
        checks[cid] = res
    # 3. the comparison bound (20)
    lam, delta = certificate.lam, certificate.delta
    V0 = float(V[0])
    ratio = delta / lam
    bound20 = ratio + (V0 - ratio) * np.exp(-lam * run.t)
    checks["comparison_20"] = _inequality(
        "comparison_20", V, bound20, np.abs(V) + np.abs(bound20), run, x, chain, "V",
        lambda a, j: ratio + (a["V"] * 0 + V0 - ratio) * math.exp(-lam * run.t[j]),
        neurons, controller, "V(t) <= (20) at the samples (equal at t = 0)",
        tol=ROUNDING_RTOL * (np.abs(V) + np.abs(bound20)) + noise, skip_first=True)
    # 4. the ultimate bound on ‖x‖
    lam_min_P = certificate.lam_min_P
    envelope = np.sqrt(2 * np.maximum(bound20, 0) / lam_min_P)
    x_norm = values["x_norm"]
    env = _inequality("ultimate_bound", x_norm, envelope, x_norm + envelope, run, x, chain,
                      "x_norm", lambda a, j: envelope[j], neurons, controller,
                      "‖x(t)‖ <= √(2V̄(t)/λ_min(P)) at the samples",
                      tol=ROUNDING_RTOL * (x_norm + envelope)
                      + np.sqrt(2 * noise / lam_min_P))
    b = certificate.x_bound
    outside = np.flatnonzero(x_norm > b)
    entry_observed = 0.0 if outside.size == 0 else (
        float(run.t[outside[-1] + 1]) if outside[-1] + 1 < run.t.size else math.inf)
    target = (1 + ENTRY_SLACK) ** 2 * ratio
    entry_predicted = 0.0 if V0 <= target else math.log((V0 - ratio) / (target - ratio)) / lam
    ends_inside = bool(x_norm[-1] <= b)
    status = env.status
    if status != VIOLATED and not ends_inside:
        status = INCONCLUSIVE
    detail = (f"{env.detail}; ‖x(T)‖ = {x_norm[-1]:.4g} {'<=' if ends_inside else '>'} "
              f"b = {b:.6g}; entered b at t = {entry_observed:.4g} s, the bound predicts "
              f"‖x‖ <= {1 + ENTRY_SLACK:g}·b from t = {entry_predicted:.4g} s")
    checks["ultimate_bound"] = replace(env, status=status, detail=detail,
                                       worst={**env.worst, "x_bound": b,
                                              "entry_observed": entry_observed,
                                              "entry_predicted": entry_predicted,
                                              "ends_inside": ends_inside})
    # 5. the assumptions along the run
    if thm2:
        checks["assumption.eta"] = _assumption_merge(
            static["assumption.eta"], _inequality(
                "assumption.eta", values["f_norm"], values["eta"],
                values["f_norm"] + values["eta"], run, x, chain, "f_norm", "eta", neurons,
                controller, "‖f(t)‖ <= η(‖x(t)‖) along the run"))
        diag = np.allclose(certificate.Gamma, np.diag(np.diag(certificate.Gamma)), 0, 0)
        nonneg = bool(np.all(np.asarray(scenario.theorem2.Delta0) >= 0))
        lemma = _lemma_results("thm2")["lyapunov.thm2_invariance"]
        proof = (("Γ diagonal and Δ̂(0) >= 0: each Δ̂ᵢ̇ >= −Γᵢᵢκ₂Δ̂ᵢ keeps Δ̂ >= 0, and Ψ >= 0 "
                  "(lemma lyapunov.thm2_invariance, symbolic)",
                  PROVED if lemma.passed else VIOLATED, True) if diag and nonneg else
                 ("Γ not diagonal or Δ̂(0) has a negative entry: no proof", INCONCLUSIVE, False))
        checks["assumption.Delta_hat_Psi"] = _inequality(
            "assumption.Delta_hat_Psi", -values["psi"], np.zeros_like(values["psi"]),
            np.abs(values["psi"]) + 1e-300, run, x, chain, lambda a, j: -a["psi"],
            lambda a, j: 0.0, neurons, controller,
            "Δ̂ᵀΨ >= 0 along the run", decisive=proof)
    else:
        checks["assumption.eps_N"] = _assumption_merge(
            static["assumption.eps_N"], _inequality(
                "assumption.eps_N", values["eps_norm"],
                np.full_like(values["eps_norm"], certificate.eps_N),
                values["eps_norm"] + certificate.eps_N, run, x, chain, "eps_norm",
                lambda a, j: certificate.eps_N,
                neurons, controller, "‖ε(t)‖ <= ε_N along the run"))
    checks["assumption.lam_min_Q"] = static["assumption.lam_min_Q"]
    for cid, lhs, rhs, what in (
            ("assumption.c0", values["frob_I_M_inv"], np.full_like(V, certificate.c0),
             "‖I − M⁻¹(q(t))‖_F <= c₀ along the run"),
            ("assumption.m", np.full_like(V, certificate.m), values["lam_min_M_inv"],
             "m <= λ_min(M⁻¹(q(t))) along the run")):
        st = static[cid]
        arm_in_box = bool(np.all(run.spec.p >= scenario.uncertainty.lower())
                          and np.all(run.spec.p <= scenario.uncertainty.upper()))
        decisive = (st.parts[0]["what"], st.parts[0]["status"] if arm_in_box else INCONCLUSIVE,
                    st.parts[0]["decisive"] and arm_in_box)
        sides = (("frob_I_M_inv", lambda a, j: certificate.c0) if cid.endswith("c0") else
                 (lambda a, j: certificate.m, "lam_min_M_inv"))
        res = _inequality(cid, lhs, rhs, np.abs(lhs) + np.abs(rhs), run, x, chain, *sides,
                          neurons, controller, what, decisive=decisive)
        if res.status == PROVED:
            res = replace(res, detail=f"{st.detail}; {_sample_text(res.samples, res.worst)}")
        checks[cid] = res
    checks["assumption.in_S"] = _in_S(run, x, scenario)
    # 6. closure
    W_tilde0 = certificate.W - unpack_state(run.s[:, 0], controller, neurons)["W_hat"]
    level_parts = {"x0": x[:, 0], "P": certificate.P, "W_tilde0": W_tilde0,
                   "F": certificate.F, "delta": delta, "lam": lam}
    if thm2:
        level_parts["Delta_tilde0"] = certificate.Delta - run.s[-len(certificate.Delta):, 0]
        level_parts["Gamma"] = certificate.Gamma
    V0_exact, ratio_exact = exact_level(**level_parts)
    level = max(V0_exact, ratio_exact)
    ext = closure_extent(P=certificate.P, level=level, x_box=np.array(scenario.verify.x_box))
    names = ("e₁", "e₂", "ė₁", "ė₂")
    axis = ext["worst_axis"]
    if ext["inside"]:
        closure = CheckResult("closure", PROVED,
                              f"the region V <= {float(level):.6g} reaches at most "
                              f"{ext['ratio']:.3g} of the x-box (exact arithmetic)",
                              worst={"margin": 1 - ext["ratio"], **ext,
                                     "level": float(level)},
                              parts=({"what": "ellipsoid in box, exact", "status": PROVED,
                                      "decisive": True},))
    else:
        closure = CheckResult(
            "closure", INCONCLUSIVE,
            f"not self-consistent: the bound promises only V <= max(V(0), δ/λ) = "
            f"{float(level):.6g}, a region reaching |{names[axis]}| = {ext['extent'][axis]:.4g}"
            f", {ext['ratio']:.3g} times the box |{names[axis]}| <= {ext['x_box'][axis]:g} on "
            f"which ε_N was established (exact arithmetic)",
            worst={"margin": 1 - ext["ratio"], **ext, "level": float(level)},
            parts=({"what": "ellipsoid in box, exact", "status": INCONCLUSIVE,
                    "decisive": False},))
    checks["closure"] = closure
    late = _limsup_window(run.t, sim.t_final)
    limsup = float(np.max(x_norm[late])) if late.any() and not run.failure else math.inf
    numbers = {"V0": V0, "delta_over_lam": ratio, "x_bound": b, "limsup_x": limsup,
               "tightness_ratio": b / limsup if limsup > 0 and math.isfinite(limsup) else None,
               "entry_observed": entry_observed, "entry_predicted": entry_predicted,
               "closure": {"inside": ext["inside"], "ratio": ext["ratio"],
                           "level": float(level)}}
    if series:
        numbers["series"] = {"t": run.t, "V": V, "bound20": bound20, "x_norm": x_norm,
                             "envelope": envelope, "x_bound": b, "ratio": ratio}
    order = [cid for cid in CHECK_TITLES if cid in checks]
    return [checks[cid] for cid in order], numbers


def _assumption_merge(static: CheckResult, along: CheckResult) -> CheckResult:
    status = combine([(p["what"], p["status"], p["decisive"])
                      for p in static.parts + along.parts])
    worst = along.worst if along.status == VIOLATED or static.status != VIOLATED else \
        static.worst
    detail = static.detail + "; " + along.detail
    if along.status == VIOLATED:
        detail = along.detail + "; " + static.detail
    return CheckResult(static.id, status, detail, worst, along.samples + static.samples,
                       static.parts + along.parts)


def _in_S(run: RunData, x: np.ndarray, scenario: Scenario) -> CheckResult:
    cfg = scenario.verify
    box = np.array(cfg.x_box)
    lo, hi = scenario.uncertainty.lower(), scenario.uncertainty.upper()
    p, d = run.spec.p, run.spec.d
    problems = []
    bad_arm = [PARAM_NAMES[i] for i in range(len(p)) if not lo[i] <= p[i] <= hi[i]]
    if bad_arm:
        problems.append(f"the arm's {', '.join(bad_arm)} lie outside the uncertainty box")
    bad_d = [i for i in range(2) if not cfg.disturbance[i].contains(float(d[i]))]
    if bad_d:
        problems.append(
            f"the disturbance amplitude d = {[float(v) for v in d]} lies outside the range "
            f"{[[iv.lo, iv.hi] for iv in cfg.disturbance]} the certificate covers")
    ratio = np.max(np.abs(x) / box[:, None], axis=0)
    i = int(np.argmax(ratio))
    if ratio[i] > 1:
        problems.append(f"x(t) leaves the x-box at t = {run.t[np.argmax(ratio > 1)]:.4f} s "
                        f"(up to {ratio[i]:.3g} times its half-width)")
    worst = {"margin": float(1 - ratio[i]), "relative_margin": float(1 - ratio[i]),
             "t": float(run.t[i]), "x": [float(v) for v in x[:, i]],
             "lhs": float(ratio[i]), "rhs": 1.0}
    if problems:
        return CheckResult("assumption.in_S", VIOLATED,
                           "the run is outside S, where ε_N (η) was established: "
                           + "; ".join(problems), worst, samples=int(run.t.size),
                           parts=({"what": "run in S", "status": VIOLATED,
                                   "decisive": False},))
    return CheckResult("assumption.in_S", SAMPLED,
                       f"arm in the uncertainty box and d in the disturbance range (exact); "
                       f"x(t) in the x-box at all {run.t.size} samples (largest "
                       f"{ratio[i]:.3g} of the half-width)", worst,
                       samples=int(run.t.size),
                       parts=({"what": "arm and d in their sets, exact", "status": PROVED,
                               "decisive": False},
                              {"what": "x(t) in the x-box at the samples", "status": SAMPLED,
                               "decisive": False}))


# --------------------------------------------------------------------------- runs
def draw_runs(scenario: Scenario, n: int, seed: int) -> list[RunSpec]:
    """Draw Monte Carlo runs from the scenario's ranges.

    Parameters
    ----------
    scenario : Scenario
        ``[verify]`` ranges and the uncertainty box.
    n : int
        Number of runs.
    seed : int
        Root seed.

    Returns
    -------
    list of RunSpec
        Run i uses ``numpy.random.default_rng(SeedSequence(seed).spawn(n)[i])``: e(0), ė(0),
        the varying arm parameters and d, each uniform in its range.

    Notes
    -----
    One child seed per run, so a run's draws do not depend on how the runs are scheduled.
    """
    cfg = scenario.verify
    lo, hi = scenario.uncertainty.lower(), scenario.uncertainty.upper()
    specs = []
    for i, child in enumerate(np.random.SeedSequence(seed).spawn(n)):
        rng = np.random.default_rng(child)
        e0 = np.array([rng.uniform(iv.lo, iv.hi) for iv in cfg.initial_e])
        de0 = np.array([rng.uniform(iv.lo, iv.hi) for iv in cfg.initial_de])
        p = lo + (hi - lo) * rng.random(lo.size)
        d = np.array([rng.uniform(iv.lo, iv.hi) for iv in cfg.disturbance])
        specs.append(RunSpec(index=i, e0=e0, de0=de0, p=p, d=d))
    return specs


def _default_spec(scenario: Scenario, d_scale: float = 1.0) -> RunSpec:
    return RunSpec(index=-1, e0=np.array(scenario.initial.e),
                   de0=np.array(scenario.initial.de), p=scenario.robot_true.vector(),
                   d=np.ones(2) * d_scale)


@dataclass(frozen=True)
class _Context:
    """What a Monte Carlo worker needs (plain, picklable data)."""

    scenario: Scenario
    controller: str
    design: ControllerDesign
    flip_weight_sign: bool
    certificates: tuple = ()
    statics: tuple = ()


def _fn_of(context: _Context) -> ControllerFunctions:
    return closed_loop(context.controller, context.scenario.flnn, context.scenario.trajectory,
                       flip_weight_sign=context.flip_weight_sign)


def _simulate_task(spec: RunSpec, context: _Context) -> tuple:
    """Monte Carlo phase 1: integrate one run, return its x(t) (joined into S)."""
    run = integrate(fn=_fn_of(context), scenario=context.scenario, design=context.design,
                    spec=spec)
    x = _x_of(_fn_of(context), context.scenario, run.t, run.s)
    return spec.index, run.t, x, run.failure


def _check_task(spec: RunSpec, context: _Context) -> dict:
    """Monte Carlo phase 2: integrate one run again (deterministic) and run every check."""
    fn = _fn_of(context)
    run = integrate(fn=fn, scenario=context.scenario, design=context.design, spec=spec)
    sim = context.scenario.simulation
    out = {"spec": spec.as_dict(), "failure": run.failure, "certificates": {}}
    for certificate, static in zip(context.certificates, context.statics, strict=True):
        chain = chain_function(fn, certificate, context.design, rtol=sim.rtol, atol=sim.atol)
        checks, numbers = run_checks(certificate, run=run, chain=chain,
                                     scenario=context.scenario, static=static,
                                     neurons=fn.neurons, controller=context.controller,
                                     fn=fn, design=context.design)
        out["certificates"][certificate.label] = {
            "checks": {c.id: {"status": c.status,
                              "margin": c.worst.get("margin"),
                              "relative_margin": c.worst.get("relative_margin"),
                              "t": c.worst.get("t"), "detail": c.detail} for c in checks},
            **{k: v for k, v in numbers.items() if k != "series"}}
    return _jsonable(out)


def _progress(total: int, description: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=description, unit="run", disable=not sys.stderr.isatty(),
                leave=False)


class _Runner:
    """Where Monte Carlo runs go: in-process, a local process pool, or a Dask cluster.

    One pool (or client) serves every phase of a :func:`verify` call, so the workers pay
    their start-up (importing CasADi, building the closed loop) once. The pool uses the
    ``spawn`` start method: a script that calls :func:`verify` with workers > 1 needs the
    usual ``if __name__ == "__main__":`` guard.
    """

    def __init__(self, *, workers: int, scheduler: str | None) -> None:
        self.workers, self.scheduler = workers, scheduler
        self.pool = self.client = None

    def __enter__(self) -> _Runner:
        if self.scheduler:
            from distributed import Client

            self.client = Client(self.scheduler, set_as_default=False, timeout="15s")
        elif self.workers > 1:
            self.pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"))
        return self

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
        if self.pool is not None:
            self.pool.shutdown(cancel_futures=True)

    def map(self, task, specs: list[RunSpec], context: _Context, description: str) -> list:
        """Run ``task(spec, context)`` for every spec; results in the order of ``specs``."""
        results = {}
        bar = _progress(len(specs), description)
        try:
            if self.client is not None:
                from distributed import as_completed

                with self.client.as_current():
                    ctx = self.client.scatter(context, broadcast=True)
                    futures = self.client.map(task, specs, context=ctx, pure=False)
                    for future in as_completed(futures):
                        value = future.result()
                        results[_index(value)] = value
                        bar.update()
                completed = ()
            elif self.pool is not None:
                futures = [self.pool.submit(task, spec, context) for spec in specs]
                completed = (f.result() for f in concurrent.futures.as_completed(futures))
            else:
                completed = (task(spec, context) for spec in specs)
            for value in completed:
                results[_index(value)] = value
                bar.update()
        finally:
            bar.close()
        return [results[spec.index] for spec in specs]


def _index(value) -> int:
    return value[0] if isinstance(value, tuple) else value["spec"]["index"]


# --------------------------------------------------------------------------- faults
def _fault_design(name: str | None, scenario: Scenario, controller: str,
                  design: ControllerDesign) -> ControllerDesign:
    if name == "P_other_Q":
        P = lyapunov_design(scenario, Q=2 * scenario.matrix("theorem1.Q")).P
        return controller_design(scenario, P=P, c0=design.c0, m=design.m)
    if name == "m_nominal":
        q2 = np.linspace(-np.pi, np.pi, 4001)
        M = model_functions().M.map(q2.size)(np.vstack([np.zeros_like(q2), q2]),
                                              scenario.robot_nominal.vector())
        M = np.array(M).reshape(2, q2.size, 2).transpose(1, 0, 2)
        m_nominal = 1.0 / float(np.linalg.eigvalsh(M)[:, -1].max())
        return controller_design(scenario, c0=design.c0, m=m_nominal)
    return design


def _fault_certificate(name: str | None, certificate):
    if name == "eps_underestimated":
        if certificate.theorem == "thm1":
            eps = 0.5 * certificate.eps_N
            numbers = theorem1_numbers(
                lam_min_Q=certificate.lam_min_Q, lam_max_P=certificate.lam_max_P,
                lam_min_P=certificate.lam_min_P, PB_norm=certificate.PB_norm,
                c0=certificate.c0, kappa=certificate.kappa, nu=certificate.nu,
                lam_max_F_inv=certificate.lam_max_F_inv,
                lam_min_F_inv=certificate.lam_min_F_inv, W_norm=certificate.W_norm,
                eps_N=eps, gamma=certificate.gamma)
            return replace(certificate, eps_N=eps, delta=numbers["delta"],
                           x_bound=numbers["x_bound"], W_tilde_bound=numbers["W_tilde_bound"])
        eta = 0.5 * certificate.eta
        Delta = np.array([*eta, *certificate.Delta[3:]])
        delta = (0.5 * certificate.kappa1 * certificate.W_norm**2
                 + 0.5 * certificate.kappa2 * float(Delta @ Delta) + certificate.nu)
        return replace(certificate, eta=eta, Delta=Delta, delta=delta,
                       x_bound=math.sqrt(2 * delta / (certificate.lam * certificate.lam_min_P)))
    if name == "lambda_no_minus_one" and certificate.theorem == "thm1":
        lam = min(certificate.lam_min_Q / certificate.lam_max_P,
                  certificate.kappa / certificate.lam_max_F_inv)
        return replace(certificate, lam=lam,
                       x_bound=math.sqrt(2 * certificate.delta / (lam * certificate.lam_min_P)),
                       W_tilde_bound=math.sqrt(2 * certificate.delta
                                               / (lam * certificate.lam_min_F_inv)))
    return certificate


# --------------------------------------------------------------------------- orchestration
_BASE_SAMPLES: dict = {}


def _base_samples(scenario: Scenario, design: ControllerDesign) -> SampleSet:
    # f of (5) and φ of (6) depend on the design only through k_p, k_v and the nominal arm
    key = (scenario.verify, scenario.uncertainty, scenario.simulation.t_final,
           scenario.flnn, scenario.trajectory, _digest([design.kp, design.kv], design.p0))
    if key not in _BASE_SAMPLES:
        _BASE_SAMPLES[key] = sample_set(scenario, design)
    return _BASE_SAMPLES[key]


def _best_gamma_fixed(certificate_kwargs: dict, W_norm: float, eps_N: float) -> float:
    """γ minimising the thm1 bound for a fixed (‖W‖, ε_N)."""
    from scipy.optimize import minimize_scalar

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


def _subject(*, scenario: Scenario, controller: str, design: ControllerDesign,
             certificates: list, samples: SampleSet, runs: list[RunData],
             fn: ControllerFunctions, series: bool) -> dict:
    """Check every certificate on the (in-process) runs; the default run is ``runs[0]``."""
    sim = scenario.simulation
    out = {}
    for certificate in certificates:
        static = static_checks(certificate, scenario=scenario, design=design, samples=samples)
        chain = chain_function(fn, certificate, design, rtol=sim.rtol, atol=sim.atol)
        checks, numbers = run_checks(certificate, run=runs[0], chain=chain,
                                     scenario=scenario, static=static, neurons=fn.neurons,
                                     controller=controller, series=series, fn=fn,
                                     design=design)
        out[certificate.label] = {"certificate": certificate, "static": static,
                                  "checks": checks, "numbers": numbers}
    return out


def _weight_fit(samples, scenario, design, rho, W0=None):
    """A Theorem 1 weight fit with the local search (warm-started)."""
    def fit(s, previous):
        start = W0 if previous is None else previous.W
        return fit_ideal_weights(s, kappa=design.kappa, rho=rho, W0=start)
    return fit_with_search(samples, scenario, design, fit)


def _with_search(certificate, log: dict):
    return replace(certificate, fit={**certificate.fit, "search": log})


def _verify_controller(*, scenario: Scenario, controller: str, base_design: ControllerDesign,
                       monte_carlo: int, seed: int, runner: _Runner, tighten: bool,
                       fault: str | None, log) -> dict:
    wall: dict = {}
    start = time.perf_counter()
    cfg_Q = scenario.matrix("theorem1.Q")
    lam_min_Q = float(np.linalg.eigvalsh(cfg_Q)[0])
    if controller == "thm1" and lam_min_Q <= 1:
        raise ScenarioError("theorem1.Q", f"must have λ_min(Q) > 1 for Theorem 1 to apply "
                                          f"(got λ_min(Q) = {lam_min_Q:.6g}): λ = (λ_min(Q) − 1)"
                                          f"/λ_max(P) would not be positive, so (19) would "
                                          f"give no decay and no ultimate bound")
    tighten = tighten and fault is None
    design = _fault_design(fault, scenario, controller, base_design)
    fn = closed_loop(controller, scenario.flnn, scenario.trajectory,
                     flip_weight_sign=fault == "weight_sign")
    default_spec = _default_spec(scenario, 3.0 * max(iv.hi for iv in scenario.verify.disturbance)
                                 if fault == "disturbance" else 1.0)
    default_run = integrate(fn=fn, scenario=scenario, design=design, spec=default_spec)
    if default_run.failure:
        log(f"verify: {controller}: the default run stopped early: {default_run.failure}")
    specs = draw_runs(scenario, monte_carlo, seed) if monte_carlo else []
    context = _Context(scenario=scenario, controller=controller, design=design,
                       flip_weight_sign=fault == "weight_sign")
    mc_states = runner.map(_simulate_task, specs, context, f"{controller}: simulate") \
        if specs else []
    wall["simulate"] = time.perf_counter() - start
    t0 = time.perf_counter()
    runs_for_S = [(default_run.t, _x_of(fn, scenario, default_run.t, default_run.s),
                   default_spec.p)]
    runs_for_S += [(t, x, specs[i].p) for i, (_, t, x, _) in enumerate(mc_states)]
    samples = join_runs(_base_samples(scenario, design), scenario, design, tuple(runs_for_S))
    wall["samples"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    opt = new_design = new_run = None

    def tightened_run(P):
        nonlocal samples
        d = controller_design(scenario, P=P, c0=design.c0, m=design.m)
        r = integrate(fn=fn, scenario=scenario, design=d, spec=default_spec)
        samples = join_runs(samples, scenario, d,
                            ((r.t, _x_of(fn, scenario, r.t, r.s), default_spec.p),))
        return d, r

    base_certs, tight_cert = [], None
    if controller == "thm1":
        PB2 = float(np.linalg.norm(design.P[:, 2:4])) ** 2
        fits = {}
        fits["paper"], samples, logs = _weight_fit(samples, scenario, design, PB2)
        search_logs = {"paper": logs}
        if tighten:
            paper_probe = theorem1_certificate(design=design, Q=cfg_Q, fit=fits["paper"],
                                               gamma=1.0, label="paper")
            front = pareto_front(samples, kappa=design.kappa,
                                 rhos=PB2 * np.logspace(-1, 2, 8))
            gamma, j = optimise_gamma(front, **{k: v for k, v in _thm1_kwargs(
                paper_probe).items() if k != "lam_min_F_inv"})
            fits["gamma"], samples, search_logs["gamma"] = _weight_fit(
                samples, scenario, design, PB2 / gamma, front[j].W)
            opt = optimise_Q(scenario, design, theorem="thm1", front=front)
            new_design, new_run = tightened_run(opt["P"])
            fits["Q+gamma"], samples, search_logs["Q+gamma"] = _weight_fit(
                samples, scenario, new_design, opt["PB_norm"] ** 2 / opt["gamma"],
                front[opt["index"]].W)
        # every fit holds on every sample, the later searches' and runs' included
        for label, fit in fits.items():
            fit = cover_samples(fit, samples)
            d, Q = (new_design, opt["Q"]) if label == "Q+gamma" else (design, cfg_Q)
            gamma = 1.0
            if label != "paper":
                probe = theorem1_certificate(design=d, Q=Q, fit=fit, gamma=1.0, label=label)
                gamma = _best_gamma_fixed(_thm1_kwargs(probe), fit.W_norm, fit.eps_N)
            cert = _with_search(theorem1_certificate(design=d, Q=Q, fit=fit, gamma=gamma,
                                                     label=label), search_logs[label])
            if label == "Q+gamma":
                tight_cert = cert
            else:
                base_certs.append(cert)
    else:
        if tighten:           # δ₂ does not depend on Q: optimise Q first, then fit η once
            opt = optimise_Q(scenario, design, theorem="thm2", delta2=1.0)
            new_design, new_run = tightened_run(opt["P"])
        eta_fit, samples, eta_log = fit_with_search(samples, scenario, design,
                                                    lambda s, previous: fit_eta(s))
        base_certs.append(_with_search(theorem2_certificate(
            design=design, Q=cfg_Q, fit=eta_fit, label="paper"), eta_log))
        if tighten:
            tight_cert = _with_search(theorem2_certificate(
                design=new_design, Q=opt["Q"], fit=eta_fit, label="Q"), eta_log)
            opt = {**opt, "bound": opt["bound"] * math.sqrt(tight_cert.delta),
                   "paper_bound": opt["paper_bound"] * math.sqrt(tight_cert.delta)}
    base_certs[0] = _fault_certificate(fault, base_certs[0])
    wall["certificate"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    result = {"design": design, "samples": samples, "subjects": {}, "runs": {},
              "tightened": None}
    result["subjects"]["base"] = _subject(scenario=scenario, controller=controller,
                                          design=design, certificates=base_certs,
                                          samples=samples, runs=[default_run], fn=fn,
                                          series=True)
    result["runs"]["base"] = default_run
    if tight_cert is not None:
        result["subjects"]["tightened"] = _subject(
            scenario=scenario, controller=controller, design=new_design,
            certificates=[tight_cert], samples=samples, runs=[new_run], fn=fn, series=True)
        result["runs"]["tightened"] = new_run
        result["tightened"] = {"design": new_design, "optimisation": opt}
    wall["checks"] = time.perf_counter() - t0
    if specs:
        t0 = time.perf_counter()
        statics = tuple(result["subjects"]["base"][c.label]["static"] for c in base_certs)
        context = replace(context, certificates=tuple(base_certs), statics=statics)
        result["monte_carlo"] = runner.map(_check_task, specs, context, f"{controller}: check")
        wall["monte_carlo_checks"] = time.perf_counter() - t0
    result["wall"] = wall
    return result


def _mc_summary(records: list[dict], labels: list[str]) -> dict:
    out = {"runs": len(records),
           "failed_runs": [r["spec"]["index"] for r in records if r["failure"]]}
    for label in labels:
        per_check: dict = {}
        ratios = []
        for r in records:
            cert = r["certificates"][label]
            if cert.get("tightness_ratio") is not None:
                ratios.append(cert["tightness_ratio"])
            for cid, c in cert["checks"].items():
                entry = per_check.setdefault(cid, {"violated": 0, "inconclusive": 0,
                                                   "held on samples": 0, "proved": 0,
                                                   "worst_relative_margin": None,
                                                   "worst_run": None, "worst_margin": None})
                entry[c["status"]] += 1
                rel = c["relative_margin"]
                if rel is not None and (entry["worst_relative_margin"] is None
                                        or rel < entry["worst_relative_margin"]):
                    entry["worst_relative_margin"] = rel
                    entry["worst_margin"] = c["margin"]
                    entry["worst_run"] = r["spec"]["index"]
        q = np.quantile(ratios, [0.0, 0.05, 0.5, 0.95, 1.0]).tolist() if ratios else []
        out[label] = {
            "violations": {cid: e["violated"] for cid, e in per_check.items()},
            "inconclusive": {cid: e["inconclusive"] for cid, e in per_check.items()},
            "checks": per_check,
            "tightness_ratio": dict(zip(("min", "p05", "median", "p95", "max"), q,
                                        strict=True)) if q else {}}
    return out


def _certificate_json(entry: dict) -> dict:
    certificate = entry["certificate"]
    checks = entry["checks"]
    numbers = entry["numbers"]
    statuses = [c.status for c in checks]
    return {"constants": certificate.constants(),
            "verdict": _worst_status(statuses),
            "checks": [c.as_dict() for c in checks],
            "tightness_ratio": numbers["tightness_ratio"],
            "observed_limsup_x": numbers["limsup_x"],
            "V0": numbers["V0"], "delta_over_lam": numbers["delta_over_lam"],
            "entry_observed": numbers["entry_observed"],
            "entry_predicted": numbers["entry_predicted"],
            "closure": numbers["closure"]}


def verify(*, scenario: Scenario, controllers: tuple[str, ...] = ("thm1", "thm2"),
           monte_carlo: int = 0, seed: int = 0, workers: int | None = None,
           scheduler: str | None = None, tighten: bool = True, fault: str | None = None,
           log=print) -> VerifyReport:
    """Verify the ultimate bounds of Theorems 1 and 2 against simulated trajectories.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its ``[verify]`` section defines S and the Monte Carlo ranges).
    controllers : tuple of str
        ``thm1`` and/or ``thm2``.
    monte_carlo : int
        Number of Monte Carlo runs (0: the default run only).
    seed : int
        Root seed of the Monte Carlo draws.
    workers : int or None
        Local worker processes (default: the number of cores; 1 runs in-process).
    scheduler : str or None
        Address of a Dask scheduler; when given, the runs go to that cluster.
    tighten : bool
        Also optimise γ (Theorem 1) and Q (both) and verify the tightened certificates.
    fault : str or None
        Inject one of :data:`FAULTS` (no tightening then).
    log : callable
        Receives progress lines.

    Returns
    -------
    VerifyReport
        ``verify.json`` content, figure series, exit code.

    Raises
    ------
    ScenarioError
        When Theorem 1 does not apply (λ_min(Q) <= 1) or ``fault`` is unknown.

    Notes
    -----
    The certificate (18) is built on S joined with every simulated state in S; every check
    of :data:`CHECK_TITLES` runs on the default run and on every Monte Carlo run, and the
    same seed gives the same results on a local pool and on Dask (one seed per run).
    """
    if fault is not None and fault not in FAULTS:
        raise ScenarioError("--fault", f"must be one of {', '.join(FAULTS)} (got {fault!r})")
    if fault == "lambda_no_minus_one" and "thm1" not in controllers:
        raise ScenarioError("--fault", "lambda_no_minus_one applies to Theorem 1 only")
    workers = (os.cpu_count() or 1) if workers is None else workers
    t_start = time.perf_counter()
    base_design = controller_design(scenario)
    data = {"scenario": scenario.name, "fault": fault,
            "fault_description": FAULTS.get(fault, ""), "monte_carlo_runs": monte_carlo,
            "seed": seed, "controllers": {}}
    series: dict = {}
    statuses = []
    wall = {"inertia_bounds_and_design": time.perf_counter() - t_start}
    runner = _Runner(workers=workers if monte_carlo > 1 else 1, scheduler=scheduler
                     if monte_carlo else None)
    with runner:
        results = {c: _verify_controller(scenario=scenario, controller=c,
                                         base_design=base_design, monte_carlo=monte_carlo,
                                         seed=seed, runner=runner, tighten=tighten,
                                         fault=fault, log=log) for c in controllers}
    for controller in controllers:
        res = results[controller]
        wall[controller] = res["wall"]
        entry: dict = {"certificates": {}, "sample_set": res["samples"].counts()}
        series[controller] = {}
        for subject in ("base", "tightened"):
            for label, item in res["subjects"].get(subject, {}).items():
                cert_json = _certificate_json(item)
                cert_json["design"] = "scenario" if subject == "base" else "tightened Q"
                entry["certificates"][label] = cert_json
                statuses += [c.status for c in item["checks"]]
                series[controller][label] = item["numbers"]["series"]
        if res["tightened"] is not None:
            opt = res["tightened"]["optimisation"]
            entry["tightened_design"] = {
                "Q": opt["Q"], "P": opt["P"],
                "gamma": opt["gamma"] if controller == "thm1" else None,
                "PB_norm_fixed": opt["PB_norm"], "predicted_bound": opt["bound"],
                "nelder_mead": opt["nelder_mead"]}
        if "monte_carlo" in res:
            labels = [c for c in res["subjects"]["base"]]
            entry["monte_carlo"] = _mc_summary(res["monte_carlo"], labels)
            for record in res["monte_carlo"]:
                for label in labels:
                    statuses += [c["status"] for c in
                                 record["certificates"][label]["checks"].values()]
        entry["tightness"] = _tightness_rows(entry)
        data["controllers"][controller] = entry
    code = exit_code(statuses)
    data["passed"] = code == 0
    data["violated"] = code == 1
    data["exit_code"] = code
    data["verdict"] = {0: "every check holds", 1: "a check is violated",
                       3: "nothing is violated, but the certificate is inconclusive"}[code]
    first = data["controllers"][controllers[0]]
    data["tightness_ratio"] = first["certificates"]["paper"]["tightness_ratio"]
    wall["total"] = time.perf_counter() - t_start
    data["wall_times_s"] = _jsonable(wall)
    return VerifyReport(data=_jsonable(data), series=series, exit_code=code)


def _tightness_rows(entry: dict) -> list[dict]:
    rows = []
    for label, cert in entry["certificates"].items():
        c = cert["constants"]
        rows.append({"certificate": label, "design": cert["design"],
                     "gamma": c.get("gamma"), "lam": c["lam"], "delta": c["delta"],
                     "x_bound": c["x_bound"], "observed_limsup_x": cert["observed_limsup_x"],
                     "tightness_ratio": cert["tightness_ratio"],
                     "closure": cert["closure"]["inside"]})
    return rows


# --------------------------------------------------------------------------- writing
def _figures(report: VerifyReport, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.family": "DejaVu Sans", "svg.hashsalt": "flnn_sym",
                         "path.simplify": False})
    written = []
    for controller, by_label in report.series.items():
        same_run: dict = {}
        for label, sr in by_label.items():
            key = sr["x_norm"].tobytes()
            same_run.setdefault(key, []).append(label)
        for kind in ("V", "x"):
            fig, ax = plt.subplots(figsize=(7.0, 4.0))
            for j, (label, sr) in enumerate(by_label.items()):
                color = f"C{j}"
                labels = same_run[sr["x_norm"].tobytes()]
                if kind == "x" and labels[0] == label:
                    ax.semilogy(sr["t"], np.maximum(sr["x_norm"], 1e-300), "-", color=color,
                                label=f"‖x(t)‖, {' and '.join(labels)}"
                                      + (" (same run)" if len(labels) > 1 else ""))
                if kind == "V":
                    ax.semilogy(sr["t"], np.maximum(sr["V"], 1e-300), "-", color=color,
                                label=f"V(t), {label}")
                    ax.semilogy(sr["t"], sr["bound20"], "--", color=color,
                                label=f"bound (20), {label}")
                else:
                    ax.semilogy(sr["t"], sr["envelope"], ":", color=color,
                                label=f"envelope of (20), {label}")
                    ax.axhline(sr["x_bound"], ls="--", color=color,
                               label=f"ultimate bound {sr['x_bound']:.3g}, {label}")
            ax.set_xlabel("time t [s]")
            ax.set_ylabel("V" if kind == "V" else "‖x‖ = ‖[e; ė]‖")
            title = {"V": "Lyapunov function against the comparison bound (20)",
                     "x": "tracking error against the ultimate bound"}[kind]
            ax.set_title(f"{title} ({controller})", fontsize=10)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7, loc="best")
            fig.tight_layout()
            buffer = io.BytesIO()
            fig.savefig(buffer, format="png", dpi=110, metadata={"Software": None})
            plt.close(fig)
            path = out / "figures" / f"{'V_bound' if kind == 'V' else 'x_bound'}_{controller}.png"
            write_bytes(path, buffer.getvalue())
            written.append(path)
    return written


def _fmt(value, digits: int = 4) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _markdown(data: dict) -> str:
    lines = [f"# Verification of the ultimate bounds, scenario `{data['scenario']}`", "",
             f"Generated by `flnn-sym verify`. **Verdict: {data['verdict']}** "
             f"(exit code {data['exit_code']}).", ""]
    if data["fault"]:
        lines += [f"Injected fault `{data['fault']}`: {data['fault_description']}.", ""]
    lines += ["Verdicts: *proved* (exact rational or interval arithmetic), *held on samples* "
              "(every output sample, 10 ms apart, not proven between them), *violated* (with "
              "the counterexample), *inconclusive* (with the reason).", ""]
    for controller, entry in data["controllers"].items():
        lines += [f"## {controller}", "", f"Samples of S: {entry['sample_set']}.", "",
                  "### Tightness", "",
                  "| certificate | design | γ | λ | δ | bound on limsup ‖x‖ | observed "
                  "limsup ‖x‖ | ratio | closure |", "|---|---|---|---|---|---|---|---|---|"]
        for row in entry["tightness"]:
            lines.append(f"| {row['certificate']} | {row['design']} | {_fmt(row['gamma'])} | "
                         f"{_fmt(row['lam'])} | {_fmt(row['delta'])} | "
                         f"{_fmt(row['x_bound'])} | {_fmt(row['observed_limsup_x'])} | "
                         f"{_fmt(row['tightness_ratio'])} | "
                         f"{'inside S' if row['closure'] else 'fails'} |")
        lines.append("")
        for label, cert in entry["certificates"].items():
            c = cert["constants"]
            lines += [f"### Certificate `{label}` ({cert['design']}): {cert['verdict']}", ""]
            keys = [k for k in ("gamma", "lam_min_Q", "lam_max_P", "lam_min_P", "PB_norm",
                                "c0", "m", "kappa", "kappa1", "kappa2", "nu",
                                "lam_max_F_inv", "lam_max_Gamma_inv", "W_norm", "eps_N",
                                "eta", "Delta_norm", "lam", "delta", "delta_over_lam",
                                "x_bound", "W_tilde_bound", "Delta_tilde_bound") if k in c]
            lines.append("| " + " | ".join(keys) + " |")
            lines.append("|" + "---|" * len(keys))
            lines.append("| " + " | ".join(_fmt(c[k], 6) if not isinstance(c[k], list) else
                                           ", ".join(_fmt(v, 6) for v in c[k])
                                           for k in keys) + " |")
            fit = c["fit"]
            where = fit.get("argmax") or fit.get("tightest")
            if where:
                optimal = "optimal" if fit["optimal"] else "NOT optimal"
                lines += ["", f"Fit: {fit['solver']} {fit['status']}, relative duality gap "
                              f"{fit['relative_gap']:.1e} ({optimal}), "
                              f"{fit['working_set']} constraints in the working set. "
                              f"{'Largest residual' if 'argmax' in fit else 'Tightest sample'}"
                              f" at t = {where['t']:.4g} s, e = {_fmt(where['e'][0])}, "
                              f"{_fmt(where['e'][1])}, ė = {_fmt(where['de'][0])}, "
                              f"{_fmt(where['de'][1])}, arm {where['arm']}, d = {where['d']} "
                              f"({where['source']})."]
            lines += ["", "| # | check | verdict | worst relative margin | detail |",
                      "|---|---|---|---|---|"]
            for chk in cert["checks"]:
                margin = chk["worst"].get("relative_margin", chk["worst"].get("margin"))
                lines.append(f"| {chk['check']} | `{chk['id']}` {chk['statement']} | "
                             f"{chk['status']} | {_fmt(margin, 3)} | "
                             f"{_cell(chk['detail'])} |")
            lines.append("")
        if "monte_carlo" in entry:
            mc = entry["monte_carlo"]
            lines += [f"### Monte Carlo: {mc['runs']} runs, {len(mc['failed_runs'])} stopped "
                      f"early", ""]
            for label in (k for k in mc if k not in ("runs", "failed_runs")):
                item = mc[label]
                lines += [f"Certificate `{label}`: tightness ratio "
                          + ", ".join(f"{k} {_fmt(v)}" for k, v in item["tightness_ratio"].items())
                          + ".", "", "| check | violated | inconclusive | held | proved | "
                                     "worst relative margin (run) |", "|---|---|---|---|---|---|"]
                for cid, e in item["checks"].items():
                    lines.append(f"| `{cid}` | {e['violated']} | {e['inconclusive']} | "
                                 f"{e['held on samples']} | {e['proved']} | "
                                 f"{_fmt(e['worst_relative_margin'], 3)} ({e['worst_run']}) |")
                lines.append("")
    return "\n".join(lines) + "\n"


def write_verify(report: VerifyReport, *, out_dir: str | Path) -> list[Path]:
    """Write ``verify.json``, ``verify.md`` and the figures.

    Parameters
    ----------
    report : VerifyReport
        From :func:`verify`.
    out_dir : str or Path
        Output directory.

    Returns
    -------
    list of Path
        Files written.

    Notes
    -----
    Every file is written atomically and is byte-for-byte reproducible, except the one
    field ``wall_times_s`` of ``verify.json``; the PNGs carry no software tag or time.
    """
    out = Path(out_dir)
    written = [write_text(out / "verify.json", json_text(report.data)),
               write_text(out / "verify.md", _markdown(report.data))]
    written += _figures(report, out)
    return written
