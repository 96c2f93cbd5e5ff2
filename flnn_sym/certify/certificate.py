"""The certificate of Theorems 1 and 2: ideal weights W, ε_N, η, and every constant of (18).

The theorems assume an "ideal" weight matrix W and a bound ε_N >= ‖f − Wᵀφ‖ on a compact set
S (Theorem 1), or a bound ‖f‖ <= η = δ₁ + δ₂‖x‖ + δ₃‖x‖² (23) (Theorem 2); the paper does
not say how to obtain them. This module does it:

- :func:`sample_set` samples S = [0, t_final] × {|x_i| <= x_box_i} × uncertainty box ×
  disturbance range (the scenario's ``[verify]`` section) with scrambled Sobol points, the
  corners of the x-box and of the arm box, and the states visited by simulations, and
  evaluates the true model error f of (5) and the FLNN features φ there. f is affine in the
  disturbance amplitude d, so ‖f − Wᵀφ‖ and ‖f‖ are convex in d and their maxima over the
  disturbance range sit at its corners: every point is evaluated at every corner, which
  covers the whole range exactly.
- :func:`fit_ideal_weights` chooses W to minimise δ of (18): min ½κ‖W‖²_F + ½ρ ε² subject
  to ‖f_k − Wᵀφ_k‖ <= ε at every sample (ρ = ‖PB‖²/γ), a convex quadratically constrained
  problem, solved with CasADi's IPOPT over a working set that grows until no sample is
  violated, with a Lagrangian dual bound that certifies optimality (the duality gap).
- :func:`fit_eta` chooses δ₁, δ₂, δ₃ >= 0 of (23) to minimise ‖Δ‖² (hence δ₂ of Theorem 2)
  subject to ‖f_k‖ <= η(‖x_k‖) at every sample, with the same solver and dual check.
- :func:`theorem1_certificate` and :func:`theorem2_certificate` assemble every constant of
  (18) and of Theorem 2 with outward rounding: λ_min(Q), λ_min(P), λ_min(F⁻¹) are rounded
  down and λ_max(P), λ_max(F⁻¹), ‖PB‖_F up, each proved by exact rational arithmetic
  (:mod:`flnn_sym.proof.exact`), so that the algebraic links of the chain hold exactly.
- :func:`optimise_gamma` and :func:`optimise_Q` tighten the bound: γ of the generalised
  Young step ‖x‖‖PB‖ε_N <= (γ/2)‖x‖² + ‖PB‖²ε_N²/(2γ), and Q (hence P, hence the
  controller) at fixed ‖PB‖_F.

Soundness never rests on an optimiser: ε_N and η are re-evaluated for the returned W and δ
at every sample, so a sub-optimal solution only makes the bound looser. ε_N and η are
established on samples of S, not proven between them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from fractions import Fraction

import casadi as ca
import numpy as np
from scipy.optimize import minimize, minimize_scalar
from scipy.stats import qmc

from ..caches import cached
from ..design.controller import DELTA_SIZE, ControllerDesign, controller_functions
from ..design.lyapunov_design import lyapunov_design, solve_lyapunov
from ..design.theorem import Theorem
from ..proof import exact
from ..scenario import PARAM_NAMES, Scenario, state_matrices
from ..trajectory import trajectory_function

__all__ = [
    "SampleSet",
    "WeightFit",
    "EtaFit",
    "Theorem1Certificate",
    "Theorem2Certificate",
    "model_error_function",
    "sample_set",
    "join_runs",
    "fit_ideal_weights",
    "fit_eta",
    "pareto_front",
    "theorem1_certificate",
    "theorem2_certificate",
    "theorem1_numbers",
    "theorem2_numbers",
    "optimise_gamma",
    "optimise_Q",
    "closure_extent",
    "exact_level",
    "SOURCES",
    "NESTED_SCALES",
    "SEARCH_STARTS",
    "SEARCH_ROUNDS",
    "search_worst",
    "cover_samples",
    "fit_with_search",
    "FIT_TOL",
    "GAP_RTOL",
    "CORNER_TIMES",
    "EVAL_BLOCK",
]

SOURCES = ("sobol", "corner", "run", "search")
"""Where a sample of S comes from: scrambled Sobol points, corners of the boxes, simulations,
local maximisation of the fit's residual (:func:`search_worst`)."""

NESTED_SCALES = (1.0, 0.25, 0.0625, 0.015625)
"""The x-box is sampled at these scales (``verify.samples`` Sobol points each): S is a 9-D
set, and a single Sobol set in the whole box puts few points near x = 0, where the runs
spend most of their time and where η(‖x‖) of (23) is smallest."""

SEARCH_STARTS = 8
"""Local maximisations of the residual per round and per nested box of :func:`search_worst`,
started from the worst samples inside that box (so that a sharp maximum near x = 0 is
searched even when the worst samples overall lie near the corners of a large box)."""

SEARCH_ROUNDS = 12
"""Rounds of search-and-refit before a fit is accepted as is (each round adds the local
maxima that break the current bound and refits)."""

FIT_TOL = 1e-9
"""Relative violation ‖f_k − Wᵀφ_k‖² <= s (1 + FIT_TOL) below which the working set stops
growing; ε_N itself is always the exact maximum over every sample for the returned W."""

GAP_RTOL = 1e-6
"""Largest accepted relative duality gap (primal − dual)/primal of a fit: the optimality check."""

CORNER_TIMES = 64
"""Times (uniform on [0, t_final]) at which every corner of the x-box and arm box is sampled."""

EVAL_BLOCK = 65536
"""Samples per call of the mapped model-error function (bounds the memory of one call)."""

_WORKING_BLOCK = 256
"""Samples added to the working set per iteration of a fit (the worst violators)."""


# --------------------------------------------------------------------------- samples of S
@cached(maxsize=16)
def model_error_function(flnn, trajectory) -> ca.Function:
    """f of (5) and φ of (6) at a point (t, x, p, d) of S, as a named CasADi function.

    Parameters
    ----------
    flnn : FLNNConfig
        The network (fixes φ).
    trajectory : Trajectory
        q_d(t), τ_d(t).

    Returns
    -------
    casadi.Function
        ``flnn_verify_model_error(t, x, p, d, k) -> (f, phi)`` with x = [e; ė] (4), p the arm
        (9), d the disturbance amplitudes (2), k the packed design constants.

    Notes
    -----
    Built from the ``outputs`` function of :func:`flnn_sym.design.controller.controller_functions`
    at q = q_d(t) + e, q̇ = q̇_d(t) + ė (Ŵ plays no part in f or φ), so f is exactly the model
    error of (5) that the closed loop sees.
    """
    fn = controller_functions(Theorem.THM1, flnn, trajectory)
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 4)
    p, d = ca.SX.sym("p", len(PARAM_NAMES)), ca.SX.sym("d", 2)
    k = ca.SX.sym("k", fn.outputs.size1_in(4))
    q_d, dq_d, _, _ = trajectory_function(trajectory)(t)
    s = ca.vertcat(q_d + x[0:2], dq_d + x[2:4], ca.SX.zeros(2 * flnn.neurons))
    out = fn.outputs(t, s, p, d, k)
    names = fn.outputs.name_out()
    return ca.Function("flnn_verify_model_error", [t, x, p, d, k],
                       [out[names.index("f")], out[names.index("phi")]],
                       ["t", "x", "p", "d", "k"], ["f", "phi"])


@dataclass(frozen=True)
class SampleSet:
    """Samples of S with the model error and the features evaluated.

    Parameters
    ----------
    t : (K,) ndarray
        Times. [s]
    x : (4, K) ndarray
        States x = [e; ė].
    p : (9, K) ndarray
        Arms.
    source : (K,) ndarray of int
        Index into :data:`SOURCES`.
    d_corners : (C, 2) ndarray
        Corners of the disturbance range (a single point where it is degenerate).
    phi : (N, K) ndarray
        φ at each sample (independent of d).
    f : (C, 2, K) ndarray
        f of (5) at each sample and disturbance corner.
    x_box : (4,) ndarray
        The half-widths of the x-box of S.
    t_final : float
        S covers t ∈ [0, t_final]. [s]

    Notes
    -----
    The set S of the certificate's ε_N of (9) and η of (23); arrays are column-per-sample.
    """

    t: np.ndarray
    x: np.ndarray
    p: np.ndarray
    source: np.ndarray
    d_corners: np.ndarray
    phi: np.ndarray
    f: np.ndarray
    x_box: np.ndarray
    t_final: float

    @property
    def size(self) -> int:
        """int : number of points K (each evaluated at every disturbance corner)."""
        return int(self.t.size)

    def counts(self) -> dict:
        """Return the number of points per source.

        Returns
        -------
        dict
            ``{"sobol": n, "corner": n, "run": n, "disturbance_corners": C, "total": K·C}``.

        Notes
        -----
        ``total`` counts the constraints of the fits: every point at every corner.
        """
        out = {name: int(np.sum(self.source == i)) for i, name in enumerate(SOURCES)}
        out["disturbance_corners"] = int(self.d_corners.shape[0])
        out["total"] = int(self.size * self.d_corners.shape[0])
        return out

    def residuals(self, W: np.ndarray) -> np.ndarray:
        """‖f − Wᵀφ‖ at every sample and disturbance corner.

        Parameters
        ----------
        W : (N, 2) ndarray
            Weights.

        Returns
        -------
        (C, K) ndarray
            The residual norms ‖ε‖ of Theorem 1.

        Notes
        -----
        ε = f − Wᵀφ, the approximation error of (9).
        """
        fit = W.T @ self.phi
        return np.sqrt(np.sum((self.f - fit[None]) ** 2, axis=1))

    def describe(self, corner: int, index: int, value: float) -> dict:
        """A sample as a JSON-ready dict (where on S a maximum sits).

        Parameters
        ----------
        corner, index : int
            Disturbance corner and point index.
        value : float
            The quantity attained there.

        Returns
        -------
        dict
            ``value, t, e, de, arm (the varying parameters), d, source``.

        Notes
        -----
        Only the arm parameters that vary over the uncertainty box are listed.
        """
        arm = {name: float(self.p[i, index]) for i, name in enumerate(PARAM_NAMES)
               if np.ptp(self.p[i]) > 0}
        return {"value": float(value), "t": float(self.t[index]),
                "e": [float(v) for v in self.x[0:2, index]],
                "de": [float(v) for v in self.x[2:4, index]], "arm": arm,
                "d": [float(v) for v in self.d_corners[corner]],
                "source": SOURCES[int(self.source[index])]}


def _disturbance_corners(scenario: Scenario) -> np.ndarray:
    axes = [sorted({iv.lo, iv.hi}) for iv in scenario.verify.disturbance]
    return np.array([[a, b] for a in axes[0] for b in axes[1]], dtype=float)


@cached(maxsize=16)
def _mapped_model_error(flnn, trajectory, n: int) -> ca.Function:
    """:func:`model_error_function` mapped over ``n`` points (k shared), built once per n:
    the fits join a few searched points per round, always as many."""
    return model_error_function(flnn, trajectory).map("flnn_verify_model_error_map", "serial",
                                                      n, [4], [])


def _evaluate(scenario: Scenario, design: ControllerDesign, t: np.ndarray, x: np.ndarray,
              p: np.ndarray, corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    k = design.constants()
    K = t.size
    phi = np.empty((scenario.flnn.neurons, K))
    f = np.empty((corners.shape[0], 2, K))
    for start in range(0, K, EVAL_BLOCK):
        stop = min(K, start + EVAL_BLOCK)
        n = stop - start
        mapped = _mapped_model_error(scenario.flnn, scenario.trajectory, n)
        for c, corner in enumerate(corners):
            fc, ph = mapped(t[start:stop].reshape(1, -1), x[:, start:stop], p[:, start:stop],
                            np.tile(corner.reshape(2, 1), (1, n)), k)
            f[c, :, start:stop] = np.array(fc)
            if c == 0:
                phi[:, start:stop] = np.array(ph)
    return phi, f


def _in_box(p: np.ndarray, scenario: Scenario) -> bool:
    lo, hi = scenario.uncertainty.lower(), scenario.uncertainty.upper()
    return bool(np.all(p >= lo) and np.all(p <= hi))


def sample_set(scenario: Scenario, design: ControllerDesign, *,
               runs: tuple = ()) -> SampleSet:
    """Sample S densely and evaluate f of (5) and φ of (6) at every sample.

    Parameters
    ----------
    scenario : Scenario
        Supplies S (``[verify]``, the uncertainty box, t_final).
    design : ControllerDesign
        The nominal arm and gains that f and φ depend on.
    runs : tuple of (t, x, p)
        Simulated runs to join: times (T,), states x = [e; ė] (4, T), arm (9,). Only the
        samples inside S (x in the box, the arm in the uncertainty box) are joined.

    Returns
    -------
    SampleSet
        ``verify.samples`` scrambled Sobol points of (t, x, varying arm parameters) in the
        x-box scaled by each of :data:`NESTED_SCALES`, every corner of the x-box × arm box at
        :data:`CORNER_TIMES` times, and the joined runs; each at every corner of the
        disturbance range.

    Notes
    -----
    f is affine in d (τ_d = d ∘ τ_d(t) enters (5) linearly), so evaluating the disturbance
    corners covers the whole range for every convex function of f, such as ‖f − Wᵀφ‖ and
    ‖f‖.
    """
    cfg = scenario.verify
    T = scenario.simulation.t_final
    box = np.array(cfg.x_box)
    lo, hi = scenario.uncertainty.lower(), scenario.uncertainty.upper()
    varying = np.flatnonzero(lo < hi)
    t_parts, x_parts, p_parts, source = [], [], [], []
    for level, scale in enumerate(NESTED_SCALES):
        sobol = qmc.Sobol(d=1 + 4 + varying.size, scramble=True, seed=cfg.seed + level)
        u = sobol.random_base2(int(round(math.log2(cfg.samples))))
        t_parts.append(u[:, 0] * T)
        x_parts.append((2 * u[:, 1:5] - 1).T * (scale * box)[:, None])
        p_s = np.tile(lo.reshape(-1, 1), (1, u.shape[0]))
        p_s[varying] = lo[varying, None] + (hi - lo)[varying, None] * u[:, 5:].T
        p_parts.append(p_s)
        source.append(np.zeros(u.shape[0], dtype=np.int8))
    # corners of the x-box and the arm box, at CORNER_TIMES times
    signs = np.array(np.meshgrid(*[(-1.0, 1.0)] * 4, indexing="ij")).reshape(4, -1)
    arm_corners = np.array(np.meshgrid(*[(lo[i], hi[i]) for i in varying], indexing="ij")
                           ).reshape(varying.size, -1) if varying.size else np.zeros((0, 1))
    times = np.linspace(0.0, T, CORNER_TIMES)
    tt, xs, ps = [], [], []
    for time_value in times:
        for a in range(arm_corners.shape[1]):
            arm = lo.copy()
            arm[varying] = arm_corners[:, a]
            tt.append(np.full(signs.shape[1], time_value))
            xs.append(signs * box[:, None])
            ps.append(np.tile(arm.reshape(-1, 1), (1, signs.shape[1])))
    t_parts.append(np.concatenate(tt))
    x_parts.append(np.hstack(xs))
    p_parts.append(np.hstack(ps))
    source.append(np.ones(t_parts[-1].size, dtype=np.int8))
    for t_run, x_run, p_run in runs:
        p_run = np.asarray(p_run, dtype=float)
        if not _in_box(p_run, scenario):
            continue
        keep = np.all(np.abs(x_run) <= box[:, None], axis=0) & (t_run <= T)
        keep &= np.all(np.isfinite(x_run), axis=0)
        if not keep.any():
            continue
        t_parts.append(np.asarray(t_run)[keep])
        x_parts.append(np.asarray(x_run)[:, keep])
        p_parts.append(np.tile(p_run.reshape(-1, 1), (1, int(keep.sum()))))
        source.append(np.full(int(keep.sum()), 2, dtype=np.int8))
    t = np.concatenate(t_parts)
    x = np.hstack(x_parts)
    p = np.hstack(p_parts)
    corners = _disturbance_corners(scenario)
    phi, f = _evaluate(scenario, design, t, x, p, corners)
    return SampleSet(t=t, x=x, p=p, source=np.concatenate(source), d_corners=corners,
                     phi=phi, f=f, x_box=box, t_final=T)


def join_runs(samples: SampleSet, scenario: Scenario, design: ControllerDesign,
              runs: tuple, *, source: str = "run") -> SampleSet:
    """Return ``samples`` with the in-S states of more simulated runs joined.

    Parameters
    ----------
    samples : SampleSet
        Existing samples.
    scenario : Scenario
        Supplies S.
    design : ControllerDesign
        For f and φ.
    runs : tuple of (t, x, p)
        As in :func:`sample_set`.
    source : str
        One of :data:`SOURCES`, recorded for the new points.

    Returns
    -------
    SampleSet
        The union.

    Notes
    -----
    Used when a tightened design is simulated after the first certificate was built.
    """
    box = samples.x_box
    parts = []
    for t_run, x_run, p_run in runs:
        p_run = np.asarray(p_run, dtype=float)
        if not _in_box(p_run, scenario):
            continue
        keep = np.all(np.abs(x_run) <= box[:, None], axis=0) & np.all(np.isfinite(x_run), 0)
        keep &= np.asarray(t_run) <= samples.t_final
        if keep.any():
            parts.append((np.asarray(t_run)[keep], np.asarray(x_run)[:, keep],
                          np.tile(p_run.reshape(-1, 1), (1, int(keep.sum())))))
    if not parts:
        return samples
    t = np.concatenate([q[0] for q in parts])
    x = np.hstack([q[1] for q in parts])
    p = np.hstack([q[2] for q in parts])
    phi, f = _evaluate(scenario, design, t, x, p, samples.d_corners)
    return SampleSet(t=np.concatenate([samples.t, t]), x=np.hstack([samples.x, x]),
                     p=np.hstack([samples.p, p]),
                     source=np.concatenate([samples.source,
                                            np.full(t.size, SOURCES.index(source), np.int8)]),
                     d_corners=samples.d_corners, phi=np.hstack([samples.phi, phi]),
                     f=np.concatenate([samples.f, f], axis=2), x_box=samples.x_box,
                     t_final=samples.t_final)


# --------------------------------------------------------------------------- selection
def _largest(values: np.ndarray, k: int) -> np.ndarray:
    """The indices of the ``k`` largest entries of a 1-D array, increasing.

    The same set as ``np.argsort(-values)[:k]``: a partial selection (``argpartition``,
    linear time) decides it when the k-th largest value is not tied with a value outside
    the selection; when it is (or it is NaN), which of the tied entries the sort keeps is
    the sort's own choice, so the full sort decides, as before.
    """
    n = values.size
    if k <= 0:
        return np.zeros(0, dtype=np.intp)
    if k >= n:
        return np.arange(n)
    neg = -values
    part = np.argpartition(neg, k - 1)
    if np.count_nonzero(neg <= neg[part[k - 1]]) != k:
        return np.sort(np.argsort(neg)[:k])
    return np.sort(part[:k])


def _leading(values: np.ndarray, m: int) -> np.ndarray:
    """``np.argsort(-values)[:m]`` for a 1-D array: the same indices in the same order.

    Selected in linear time and then sorted when the ``m`` largest values are distinct and
    the m-th is not tied with a value outside them (the order is then the values' own);
    otherwise the full sort decides, as before.
    """
    n = values.size
    if m >= n:
        return np.argsort(-values)
    if m <= 0:
        return np.zeros(0, dtype=np.intp)
    neg = -values
    part = np.argpartition(neg, m - 1)[:m]
    order = part[np.argsort(neg[part])]
    head = neg[order]
    if np.count_nonzero(neg <= head[-1]) != m or not np.all(head[1:] > head[:-1]):
        return np.argsort(neg)[:m]
    return order



# --------------------------------------------------------------------------- local search
@cached(maxsize=16)
def _search_solver(flnn, trajectory, kind: str, t_final: float, varying: tuple,
                   constants: tuple) -> tuple[ca.Function, int]:
    """IPOPT maximising the residual over (t, x, varying arm parameters) at fixed d."""
    fn = model_error_function(flnn, trajectory)
    n = flnn.neurons
    z = ca.SX.sym("z", 1 + 4 + len(varying))
    arm = ca.SX.sym("arm", len(PARAM_NAMES))         # base arm; the varying entries replaced
    d = ca.SX.sym("d", 2)
    p = ca.vertcat(*[z[5 + varying.index(i)] if i in varying else arm[i]
                     for i in range(len(PARAM_NAMES))])
    f, phi = fn(z[0], z[1:5], p, d, ca.DM(list(constants)))
    if kind == "weights":
        W = ca.SX.sym("W", n, 2)
        objective = -ca.sumsqr(f - W.T @ phi)
        par = ca.vertcat(ca.vec(W), arm, d)
    else:
        eta = ca.SX.sym("eta", 3)
        r = ca.sqrt(ca.sumsqr(z[1:5]) + 1e-12)
        objective = -(ca.sqrt(ca.sumsqr(f) + 1e-12) - (eta[0] + eta[1] * r + eta[2] * r**2))
        par = ca.vertcat(eta, arm, d)
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": 200, "ipopt.tol": 1e-10}
    solver = ca.nlpsol(f"flnn_verify_search_{kind}", "ipopt",
                       {"x": z, "f": objective, "p": par}, opts)
    return solver, len(varying)


def search_worst(samples: SampleSet, scenario: Scenario, design: ControllerDesign, *,
                 W: np.ndarray | None = None, eta: np.ndarray | None = None,
                 starts: int = SEARCH_STARTS,
                 progress=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local maxima of the fit's residual on S, started from the worst samples.

    Parameters
    ----------
    samples : SampleSet
        Samples of S (the starts are their worst points).
    scenario : Scenario
        S's boxes and horizon.
    design : ControllerDesign
        The nominal arm and gains in f and φ.
    W : (N, 2) ndarray or None
        Maximise ‖f − Wᵀφ‖ (Theorem 1) ...
    eta : (3,) ndarray or None
        ... or ‖f‖ − η(‖x‖) (Theorem 2).
    starts : int
        Local maximisations per nested box of :data:`NESTED_SCALES`.
    progress : callable or None
        Receives the share of the local maximisations done
        (:class:`flnn_sym.progress.Progress` or a part of one).

    Returns
    -------
    t : (M,) ndarray
        Times of the local maxima. [s]
    x : (4, M) ndarray
        States.
    p : (9, M) ndarray
        Arms.

    Notes
    -----
    IPOPT over t ∈ [0, t_final], x in the x-box, the varying arm parameters in the box,
    started from the worst samples inside each nested box, at the disturbance corner of each
    start (the maximum over the range sits at a corner: the
    residual is convex in d). Sampling alone can miss a sharp maximum between samples; the
    search finds the nearby local maxima, which are then joined into S.
    """
    lo, hi = scenario.uncertainty.lower(), scenario.uncertainty.upper()
    varying = tuple(int(i) for i in np.flatnonzero(lo < hi))
    solver, nv = _search_solver(scenario.flnn, scenario.trajectory,
                                "weights" if W is not None else "eta",
                                float(samples.t_final), varying,
                                tuple(float(v) for v in design.constants()))
    if W is not None:
        value = samples.residuals(W)
    else:
        r = np.sqrt(np.sum(samples.x**2, axis=0))
        value = (np.sqrt(np.sum(samples.f**2, axis=1))
                 - (eta[0] + eta[1] * r + eta[2] * r**2)[None])
    box = samples.x_box
    depth = np.max(np.abs(samples.x) / box[:, None], axis=0)      # smallest nested box
    seen, picks = set(), []
    for scale in NESTED_SCALES:
        inside = np.flatnonzero(depth <= scale)
        if inside.size == 0:
            continue
        # at most C entries per point: the starts are among the first C(|seen| + starts)
        order = _leading(value[:, inside].ravel(), value.shape[0] * (len(seen) + starts))
        taken = 0
        for flat in order:
            c, j = np.unravel_index(int(flat), (value.shape[0], inside.size))
            k = int(inside[j])
            if k not in seen:
                seen.add(k)
                picks.append((c, k))
                taken += 1
            if taken >= starts:
                break
    lbx = np.concatenate([[0.0], -box, lo[list(varying)]])
    ubx = np.concatenate([[samples.t_final], box, hi[list(varying)]])
    t_out, x_out, p_out = [], [], []
    for c, k in picks:
        if progress is not None:
            progress(lambda: (len(t_out) / len(picks), None))
        z0 = np.concatenate([[samples.t[k]], samples.x[:, k], samples.p[list(varying), k]])
        head = W.ravel(order="F") if W is not None else np.asarray(eta, dtype=float)
        par = np.concatenate([head, samples.p[:, k], samples.d_corners[c]])
        sol = solver(x0=z0, lbx=lbx, ubx=ubx, p=par)
        z = np.clip(np.array(sol["x"]).ravel(), lbx, ubx)
        arm = samples.p[:, k].copy()
        arm[list(varying)] = z[5:5 + nv]
        t_out.append(z[0])
        x_out.append(z[1:5])
        p_out.append(arm)
    return np.array(t_out), np.array(x_out).T, np.array(p_out).T


def fit_with_search(samples: SampleSet, scenario: Scenario, design: ControllerDesign, fit,
                    *, rounds: int = SEARCH_ROUNDS):
    """Alternate a fit with :func:`search_worst` until the search breaks no bound.

    Parameters
    ----------
    samples : SampleSet
        Samples of S.
    scenario : Scenario
        S.
    design : ControllerDesign
        f and φ.
    fit : callable
        ``fit(samples, previous) -> WeightFit or EtaFit``; ``previous`` is the last fit (or
        None), for a warm start.
    rounds : int
        At most this many refits.

    Returns
    -------
    fit : WeightFit or EtaFit
        The last fit (on every sample, searched points included).
    samples : SampleSet
        ``samples`` with the searched points joined (source ``search``).
    log : dict
        ``rounds``, ``points_added``, ``settled`` (the last search found no point above the
        bound), ``largest_found`` (the largest residual the last search reached) against
        ``bound_before`` (ε_N, or 0 for η − ‖f‖, of the fit it searched), and
        ``bound_after`` (ε_N, or δ₁, of the returned fit).

    Notes
    -----
    The result is still established on samples only, but the samples now include the local
    maxima of the residual near the worst samples, so a bound that the plain samples
    underestimate between their points is caught and raised. When the last round still finds
    a larger residual, W (the shape of η) is kept and ε_N (δ₁) raised to cover it, instead of
    another refit: the returned bound holds at every known point.

    Its progress (the first fit, then each round's search and refit, out of at most
    ``rounds`` rounds) goes to :func:`flnn_sym.progress.current_log`.
    """
    from ..progress import Progress

    progress = Progress("fit on the samples of S, with a local search for larger residuals",
                        measure=f"done (at most {rounds} rounds of search and refit)")
    stages = 1 + 2 * rounds
    added, result = 0, fit(samples, None)
    progress.update(1 / stages)
    found, bound, settled = 0.0, 0.0, False
    for round_ in range(1, rounds + 1):
        is_weights = isinstance(result, WeightFit)
        t, x, p = search_worst(samples, scenario, design,
                               W=result.W if is_weights else None,
                               eta=None if is_weights else result.eta,
                               progress=progress.part(2 * round_ - 1, stages))
        progress.update(2 * round_ / stages)
        extra = join_runs(samples, scenario, design,
                          tuple((t[i:i + 1], x[:, i:i + 1], p[:, i]) for i in range(t.size)),
                          source="search")
        new = slice(samples.size, extra.size)
        if is_weights:
            found = float(extra.residuals(result.W)[:, new].max())
            bound = result.eps_N
        else:
            r = np.sqrt(np.sum(extra.x[:, new] ** 2, axis=0))
            eta = result.eta
            found = float((np.sqrt(np.sum(extra.f[:, :, new] ** 2, axis=1))
                           - (eta[0] + eta[1] * r + eta[2] * r**2)[None]).max())
            bound = 0.0
        samples = extra
        added += t.size
        if found <= bound + FIT_TOL * max(1.0, abs(bound)):
            settled = True
            result = cover_samples(result, samples)   # exact at the last points too
            break
        if round_ < rounds:
            result = fit(samples, result)  # optimal again on the enlarged set
            progress.update((2 * round_ + 1) / stages)
        else:
            # the last search still broke the bound: keep W (η's shape) and raise ε_N (δ₁)
            # to cover every sample, so that no known point of S breaks the bound
            result = cover_samples(result, samples)
    progress.update(1.0)
    progress.close(f"{round_} round{'s' if round_ > 1 else ''}")
    log = {"rounds": round_, "points_added": added, "settled": settled,
           "largest_found": found, "bound_before": bound,
           "bound_after": result.eps_N if isinstance(result, WeightFit) else
           float(result.eta[0])}
    return result, samples, log


def cover_samples(result, samples: SampleSet):
    """The same fit with its bound raised, if needed, to hold at every sample.

    Parameters
    ----------
    result : WeightFit or EtaFit
        A fit made on (a subset of) ``samples``.
    samples : SampleSet
        All samples.

    Returns
    -------
    WeightFit or EtaFit
        W unchanged and ε_N = max ‖f − Wᵀφ‖ over ``samples`` (Theorem 1), or δ₂, δ₃ unchanged
        and δ₁ raised by the largest excess ‖f‖ − η (Theorem 2); the duality gap against the
        fit's dual bound is recomputed.

    Notes
    -----
    Used when points join S after a fit (searched maxima, a later run): the bound then holds
    at every known sample, and the gap says how far from optimal the kept W is.
    """
    if isinstance(result, WeightFit):
        residual = samples.residuals(result.W)
        c, k = np.unravel_index(int(np.argmax(residual)), residual.shape)
        eps_N = float(residual[c, k])
        objective = 0.5 * result.kappa * float(np.sum(result.W**2)) + 0.5 * result.rho * eps_N**2
        gap = (objective - result.dual) / objective if objective > 0 else 0.0
        return replace(result, eps_N=eps_N, argmax=samples.describe(c, k, eps_N),
                       objective=objective, gap=float(gap),
                       optimal=bool(result.status == "Solve_Succeeded" and gap <= GAP_RTOL))
    norm_f = np.sqrt(np.sum(samples.f**2, axis=1))
    r = np.sqrt(np.sum(samples.x**2, axis=0))
    eta = result.eta.copy()
    excess = float((norm_f - (eta[0] + eta[1] * r + eta[2] * r**2)[None]).max())
    if excess > 0:
        eta[0] = math.nextafter(eta[0] + excess, math.inf)
    slack = (eta[0] + eta[1] * r + eta[2] * r**2)[None] - norm_f
    c, k = np.unravel_index(int(np.argmin(slack)), slack.shape)
    objective = 0.5 * float(eta @ eta)
    gap = (objective - result.dual) / objective if objective > 0 else 0.0
    return replace(result, eta=eta, tightest=samples.describe(c, k, float(slack[c, k])),
                   worst_excess=-float(slack[c, k]), objective=objective, gap=float(gap),
                   optimal=bool(result.status == "Solve_Succeeded" and gap <= GAP_RTOL))


# --------------------------------------------------------------------------- the fits
@dataclass(frozen=True)
class WeightFit:
    """The ideal weights of Theorem 1 for one weight ρ = ‖PB‖²/γ.

    Parameters
    ----------
    W : (N, 2) ndarray
        The weights.
    eps_N : float
        max ‖f − Wᵀφ‖ over every sample and disturbance corner (exact for this W).
    argmax : dict
        Where the maximum sits (:meth:`SampleSet.describe`).
    rho : float
        The weight ρ of ε² in the objective.
    kappa : float
        κ of (12).
    objective : float
        ½κ‖W‖² + ½ρ ε_N² (δ of (18) minus ν c₀).
    dual : float
        A Lagrangian lower bound on the optimum over all samples.
    gap : float
        (objective − dual)/objective.
    status : str
        IPOPT's return status of the last solve.
    iterations : int
        Working-set iterations.
    working_set : int
        Constraints in the last solve.
    optimal : bool
        IPOPT succeeded and gap <= :data:`GAP_RTOL`.

    Notes
    -----
    δ of (18) is ``objective`` + νc₀ for γ = ‖PB‖²/ρ.
    """

    W: np.ndarray
    eps_N: float
    argmax: dict
    rho: float
    kappa: float
    objective: float
    dual: float
    gap: float
    status: str
    iterations: int
    working_set: int
    optimal: bool

    @property
    def W_norm(self) -> float:
        """float : ‖W‖_F."""
        return float(np.linalg.norm(self.W))

    def summary(self) -> dict:
        """Return the fit as a JSON-ready dict.

        Returns
        -------
        dict
            Everything but W itself (``W_norm`` instead).

        Notes
        -----
        ``optimal`` is the optimality check.
        """
        return {"W_norm": self.W_norm, "eps_N": self.eps_N, "argmax": self.argmax,
                "rho": self.rho, "objective": self.objective, "dual_bound": self.dual,
                "relative_gap": self.gap, "solver": "ipopt", "status": self.status,
                "iterations": self.iterations, "working_set": self.working_set,
                "optimal": self.optimal}


def _ipopt(nlp: dict, name: str) -> ca.Function:
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.tol": 1e-12, "ipopt.constr_viol_tol": 1e-10, "ipopt.max_iter": 3000}
    return ca.nlpsol(name, "ipopt", nlp, opts)


def _weight_dual(phi: np.ndarray, f: np.ndarray, mu: np.ndarray, kappa: float,
                 rho: float) -> float:
    """min_W ½κ‖W‖² + Σ μ_k ‖f_k − Wᵀφ_k‖² with Σμ = ρ/2 (a lower bound on the optimum)."""
    total = mu.sum()
    if total <= 0:
        return 0.0
    mu = mu * (0.5 * rho / total)
    G = kappa * np.eye(phi.shape[0]) + 2 * (phi * mu) @ phi.T
    W = np.linalg.solve(G, 2 * (phi * mu) @ f.T)
    r = f - W.T @ phi
    return float(0.5 * kappa * np.sum(W**2) + np.sum(mu * np.sum(r**2, axis=0)))


def fit_ideal_weights(samples: SampleSet, *, kappa: float, rho: float,
                      W0: np.ndarray | None = None) -> WeightFit:
    """Ideal weights minimising δ of (18): min ½κ‖W‖² + ½ρ ε² s.t. ‖f_k − Wᵀφ_k‖ <= ε.

    Parameters
    ----------
    samples : SampleSet
        Samples of S.
    kappa : float
        κ of (12).
    rho : float
        ‖PB‖²/γ: the weight of ε_N² in δ(γ) = ½κ‖W‖² + ‖PB‖²ε_N²/(2γ) + νc₀.
    W0 : (N, 2) ndarray or None
        Warm start.

    Returns
    -------
    WeightFit
        W, ε_N (the exact maximum residual for W over every sample), where it sits, the
        dual bound and the duality gap.

    Notes
    -----
    With s = ε² the problem is a convex QCQP: min ½κ‖W‖² + ½ρ s s.t. ‖f_k − Wᵀφ_k‖² <= s.
    IPOPT solves it on a working set that starts with the largest ‖f‖ and grows by the
    worst violators until none exceeds s(1 + :data:`FIT_TOL`). For multipliers μ >= 0 with
    Σμ = ρ/2 (stationarity in s), g(μ) = min_W ½κ‖W‖² + Σμ_k‖f_k − Wᵀφ_k‖² (a ridge
    regression in closed form) is a lower bound on the optimum over every sample (weak
    duality; adding constraints only raises the optimum), so the relative gap bounds the
    sub-optimality of W.
    """
    N = samples.phi.shape[0]
    K = samples.size
    phi, f = samples.phi, samples.f                               # (N, K), (C, 2, K)

    def squared_residuals(W: np.ndarray) -> np.ndarray:          # (C·K,), corner-major
        return np.sum((f - (W.T @ phi)[None]) ** 2, axis=1).ravel()

    def columns(flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, k = np.divmod(flat, K)
        return phi[:, k], f[c, :, k].T

    if W0 is None:
        G = f.shape[0] * (phi @ phi.T) + 1e-9 * np.eye(N) * f.shape[0] * K
        W0 = np.linalg.solve(G, phi @ f.sum(axis=0).T)
    r2 = squared_residuals(W0)
    working = np.union1d(_largest(np.sum(f**2, axis=1).ravel(), _WORKING_BLOCK),
                         _largest(r2, _WORKING_BLOCK))
    W, s = W0, float(r2.max())
    status, iterations, mu = "", 0, np.zeros(0)
    while iterations < 200:
        iterations += 1
        Wsym = ca.SX.sym("W", N, 2)
        ssym = ca.SX.sym("s")
        phi_w, f_w = columns(working)
        R = ca.DM(f_w) - ca.mtimes(Wsym.T, ca.DM(phi_w))
        g = ca.sum1(R**2).T - ssym
        nlp = {"x": ca.vertcat(ca.vec(Wsym), ssym), "f": 0.5 * kappa * ca.sumsqr(Wsym)
               + 0.5 * rho * ssym, "g": g}
        solver = _ipopt(nlp, "flnn_verify_weight_fit")
        sol = solver(x0=np.concatenate([W.ravel(order="F"), [s]]), lbg=-ca.inf, ubg=0.0)
        status = solver.stats()["return_status"]
        xs = np.array(sol["x"]).ravel()
        W, s = xs[:2 * N].reshape((N, 2), order="F"), float(xs[-1])
        mu = np.maximum(np.array(sol["lam_g"]).ravel(), 0.0)
        r2 = squared_residuals(W)
        violators = np.flatnonzero(r2 > s * (1 + FIT_TOL))
        violators = violators[~np.isin(violators, working)]
        if violators.size == 0:
            break
        worst = violators[_largest(r2[violators], _WORKING_BLOCK)]
        working = np.union1d(working, worst)
    residual = samples.residuals(W)
    c, k = np.unravel_index(int(np.argmax(residual)), residual.shape)
    eps_N = float(residual[c, k])
    objective = 0.5 * kappa * float(np.sum(W**2)) + 0.5 * rho * eps_N**2
    dual = _weight_dual(*columns(working), mu, kappa, rho)
    gap = (objective - dual) / objective if objective > 0 else 0.0
    return WeightFit(W=W, eps_N=eps_N, argmax=samples.describe(c, k, eps_N), rho=float(rho),
                     kappa=float(kappa), objective=objective, dual=dual, gap=float(gap),
                     status=status, iterations=iterations, working_set=int(working.size),
                     optimal=bool(status == "Solve_Succeeded" and gap <= GAP_RTOL))


@dataclass(frozen=True)
class EtaFit:
    """The bound ‖f‖ <= η = δ₁ + δ₂‖x‖ + δ₃‖x‖² of (23) on S.

    Parameters
    ----------
    eta : (3,) ndarray
        δ₁, δ₂, δ₃ >= 0.
    tightest : dict
        The sample with the smallest slack η − ‖f‖ (:meth:`SampleSet.describe`; value = slack).
    worst_excess : float
        max (‖f‖ − η) over every sample (<= 0 when η holds on S).
    objective : float
        ½‖(δ₁, δ₂, δ₃)‖².
    dual : float
        A Lagrangian lower bound.
    gap : float
        Relative duality gap.
    status : str
        IPOPT's return status.
    iterations : int
        Working-set iterations.
    working_set : int
        Constraints in the last solve.
    optimal : bool
        IPOPT succeeded and gap <= :data:`GAP_RTOL`.

    Notes
    -----
    η of (23); ``worst_excess`` <= 0 means it holds at every sample of S.
    """

    eta: np.ndarray
    tightest: dict
    worst_excess: float
    objective: float
    dual: float
    gap: float
    status: str
    iterations: int
    working_set: int
    optimal: bool

    def summary(self) -> dict:
        """Return the fit as a JSON-ready dict.

        Returns
        -------
        dict
            δ₁…δ₃, the tightest sample, the gap and the solver status.

        Notes
        -----
        ``optimal`` is the optimality check.
        """
        return {"delta1": float(self.eta[0]), "delta2": float(self.eta[1]),
                "delta3": float(self.eta[2]), "tightest": self.tightest,
                "worst_excess": self.worst_excess, "objective": self.objective,
                "dual_bound": self.dual, "relative_gap": self.gap, "solver": "ipopt",
                "status": self.status, "iterations": self.iterations,
                "working_set": self.working_set, "optimal": self.optimal}


def fit_eta(samples: SampleSet) -> EtaFit:
    """δ₁, δ₂, δ₃ >= 0 of (23) minimising ‖Δ‖² subject to ‖f_k‖ <= η(‖x_k‖) on S.

    Parameters
    ----------
    samples : SampleSet
        Samples of S.

    Returns
    -------
    EtaFit
        The coefficients, raised if needed so that η >= ‖f‖ at every sample exactly.

    Notes
    -----
    δ₂ of Theorem 2 is ½κ₁‖W‖² + ½κ₂‖Δ‖² + ν with Δ = [δ₁, δ₂, δ₃, ‖W‖, c₀], so minimising
    δ₁² + δ₂² + δ₃² minimises it. A QP solved by IPOPT on a growing working set; the dual
    g(μ) = Σμ_k‖f_k‖ − ½‖max(0, Σμ_k v_k)‖², v_k = (1, ‖x_k‖, ‖x_k‖²), bounds the optimum.
    """
    norm_f = np.sqrt(np.sum(samples.f**2, axis=1)).max(axis=0)    # max over corners (convex)
    r = np.sqrt(np.sum(samples.x**2, axis=0))
    V = np.vstack([np.ones_like(r), r, r**2])
    working = np.argsort(-norm_f)[:_WORKING_BLOCK]
    working = np.union1d(working, np.argsort(-(norm_f / (1 + r + r**2)))[:_WORKING_BLOCK])
    eta = np.array([norm_f.max(), 0.0, 0.0])
    status, iterations, mu = "", 0, np.zeros(0)
    while iterations < 200:
        iterations += 1
        dsym = ca.SX.sym("eta", 3)
        g = ca.mtimes(ca.DM(V[:, working].T), dsym) - ca.DM(norm_f[working])
        solver = _ipopt({"x": dsym, "f": 0.5 * ca.sumsqr(dsym), "g": g},
                        "flnn_verify_eta_fit")
        sol = solver(x0=eta, lbg=0.0, ubg=ca.inf, lbx=0.0, ubx=ca.inf)
        status = solver.stats()["return_status"]
        eta = np.maximum(np.array(sol["x"]).ravel(), 0.0)
        mu = np.maximum(-np.array(sol["lam_g"]).ravel(), 0.0)
        excess = norm_f - eta @ V
        violators = np.flatnonzero(excess > FIT_TOL * norm_f)
        violators = violators[~np.isin(violators, working)]
        if violators.size == 0:
            break
        worst = violators[np.argsort(-excess[violators])][:_WORKING_BLOCK]
        working = np.union1d(working, worst)
    excess = norm_f - eta @ V
    if excess.max() > 0:   # raise δ₁ by the last rounding-level excess: η >= ‖f‖ exactly
        eta = eta.copy()
        eta[0] = math.nextafter(eta[0] + float(excess.max()), math.inf)
        excess = norm_f - eta @ V
    k = int(np.argmax(excess))
    corner = int(np.argmax(np.sqrt(np.sum(samples.f[:, :, k] ** 2, axis=1))))
    objective = 0.5 * float(eta @ eta)
    y = np.maximum(V[:, working] @ mu, 0.0)
    dual = float(mu @ norm_f[working] - 0.5 * y @ y)
    gap = (objective - dual) / objective if objective > 0 else 0.0
    return EtaFit(eta=eta, tightest=samples.describe(corner, k, -float(excess[k])),
                  worst_excess=float(excess.max()), objective=objective, dual=dual,
                  gap=float(gap), status=status, iterations=iterations,
                  working_set=int(working.size),
                  optimal=bool(status == "Solve_Succeeded" and gap <= GAP_RTOL))


def pareto_front(samples: SampleSet, *, kappa: float, rhos: np.ndarray) -> list[WeightFit]:
    """Ideal-weight fits for a range of weights ρ (the ‖W‖–ε_N trade-off).

    Parameters
    ----------
    samples : SampleSet
        Samples of S.
    kappa : float
        κ of (12).
    rhos : (J,) ndarray
        Weights ρ = ‖PB‖²/γ, increasing.

    Returns
    -------
    list of WeightFit
        One per ρ, each warm-started from the previous.

    Notes
    -----
    Every fit is an actual pair (W, ε_N(W)), so a bound computed from any of them is sound;
    :func:`optimise_gamma` and :func:`optimise_Q` search over the front. Its progress goes
    to :func:`flnn_sym.progress.current_log`.
    """
    from ..progress import Progress

    progress = Progress("Pareto front of ‖W‖ and ε_N on the samples of S",
                        measure=f"of {len(rhos)} fits done")
    fits, W = [], None
    for rho in rhos:
        fit = fit_ideal_weights(samples, kappa=kappa, rho=float(rho), W0=W)
        fits.append(fit)
        W = fit.W
        progress.update(len(fits) / len(rhos))
    progress.close()
    return fits


# --------------------------------------------------------------------------- the constants
_THM1_NAMES = {"lam_min_Q": "lambda_minQ", "lam_max_P": "lambda_maxP",
               "lam_min_P": "lambda_minP", "PB_norm": "PB", "c0": "c_0", "kappa": "kappa",
               "nu": "nu", "lam_max_F_inv": "lambda_maxFinv", "lam_min_F_inv": "lambda_minFinv",
               "W_norm": "W_norm", "eps_N": "epsilon_N", "gamma": "gamma"}
_THM2_NAMES = {"lam_min_Q": "lambda_minQ", "lam_max_P": "lambda_maxP",
               "lam_min_P": "lambda_minP", "kappa1": "kappa_1", "kappa2": "kappa_2",
               "nu": "nu", "lam_max_F_inv": "lambda_maxFinv", "lam_min_F_inv": "lambda_minFinv",
               "lam_max_Gamma_inv": "lambda_maxGammainv",
               "lam_min_Gamma_inv": "lambda_minGammainv", "W_norm": "W_norm",
               "Delta_norm": "Delta_norm"}


@cached(maxsize=2)
def _formulas(theorem: Theorem):
    """λ, δ and the bounds of :mod:`flnn_sym.derivation.lyapunov` (the proved ones), as float
    functions."""
    import sympy as sp

    from ..derivation.lyapunov import theorem1_constants, theorem2_constants

    if theorem == Theorem.THM1:
        c, names, bounds = theorem1_constants(), _THM1_NAMES, ("x_bound", "W_tilde_bound")
    else:
        c, names = theorem2_constants(), _THM2_NAMES
        bounds = ("x_bound", "W_tilde_bound", "Delta_tilde_bound")
    args = [c["symbols"][name] for name in names.values()]
    lam_delta = sp.lambdify(args, [c["lam"], c["delta"]], modules="math")
    return lam_delta, sp.lambdify(args, [c[b] for b in bounds], modules="math"), bounds


def _evaluate_formulas(theorem: Theorem, values: dict) -> dict:
    names = _THM1_NAMES if theorem == Theorem.THM1 else _THM2_NAMES
    lam_delta, bound_fn, bounds = _formulas(theorem)
    args = [float(values[key]) for key in names]
    lam, delta = lam_delta(*args)
    out = {"lam": float(lam), "delta": float(delta)}
    if lam > 0:
        out.update({b: float(v) for b, v in zip(bounds, bound_fn(*args), strict=True)})
    else:
        out.update({b: math.inf for b in bounds})
    return out


def theorem1_numbers(*, lam_min_Q: float, lam_max_P: float, lam_min_P: float, PB_norm: float,
                     c0: float, kappa: float, nu: float, lam_max_F_inv: float,
                     lam_min_F_inv: float, W_norm: float, eps_N: float,
                     gamma: float = 1.0) -> dict:
    """λ, δ of (18) and the ultimate bounds of Theorem 1, with the generalised Young step.

    Parameters
    ----------
    lam_min_Q, lam_max_P, lam_min_P : float
        Eigenvalue bounds of Q and P.
    PB_norm : float
        ‖PB‖_F.
    c0 : float
        c₀ of (11).
    kappa, nu : float
        κ of (12), ν of (10).
    lam_max_F_inv, lam_min_F_inv : float
        Eigenvalue bounds of F⁻¹.
    W_norm, eps_N : float
        ‖W‖_F and ε_N.
    gamma : float
        γ of ‖x‖‖PB‖ε_N <= (γ/2)‖x‖² + ‖PB‖²ε_N²/(2γ); the paper's step is γ = 1.

    Returns
    -------
    dict
        ``lam, delta, x_bound, W_tilde_bound, applies, reason``.

    Notes
    -----
    The formulas are those :mod:`flnn_sym.derivation.lyapunov` proves (``theorem1_constants``),
    evaluated numerically: λ(γ) = min{(λ_min(Q) − γ)/λ_max(P), κ/λ_max(F⁻¹)},
    δ(γ) = ½κ‖W‖² + ‖PB‖²ε_N²/(2γ) + νc₀ (18), limsup ‖x‖ <= √(2δ/(λ λ_min(P))) and
    limsup ‖W̃‖ <= √(2δ/(λ λ_min(F⁻¹))) from (14) and (20). The theorem applies when
    λ_min(Q) > γ (λ_min(Q) > 1 for the paper's γ = 1).
    """
    values = dict(lam_min_Q=lam_min_Q, lam_max_P=lam_max_P, lam_min_P=lam_min_P,
                  PB_norm=PB_norm, c0=c0, kappa=kappa, nu=nu, lam_max_F_inv=lam_max_F_inv,
                  lam_min_F_inv=lam_min_F_inv, W_norm=W_norm, eps_N=eps_N, gamma=gamma)
    out = _evaluate_formulas(Theorem.THM1, values)
    applies = lam_min_Q > gamma and gamma > 0 and out["lam"] > 0
    out["applies"] = applies
    out["reason"] = "" if applies else (
        f"λ_min(Q) = {lam_min_Q:.6g} is not above γ = {gamma:g}, so λ = (λ_min(Q) − γ)/"
        f"λ_max(P) = {out['lam']:.6g} is not positive and (19) gives no decay")
    if not applies:
        out["x_bound"] = out["W_tilde_bound"] = math.inf
    return out


def theorem2_numbers(*, lam_min_Q: float, lam_max_P: float, lam_min_P: float,
                     kappa1: float, kappa2: float, nu: float, lam_max_F_inv: float,
                     lam_min_F_inv: float, lam_max_Gamma_inv: float,
                     lam_min_Gamma_inv: float, W_norm: float, Delta: np.ndarray) -> dict:
    """λ₂, δ₂ and the ultimate bounds of Theorem 2.

    Parameters
    ----------
    lam_min_Q, lam_max_P, lam_min_P : float
        Eigenvalue bounds of Q and P.
    kappa1, kappa2 : float
        κ₁ of (26), κ₂ of (27).
    nu : float
        ν of (25).
    lam_max_F_inv, lam_min_F_inv : float
        Eigenvalue bounds of F⁻¹.
    lam_max_Gamma_inv, lam_min_Gamma_inv : float
        Eigenvalue bounds of Γ⁻¹.
    W_norm : float
        ‖W‖_F.
    Delta : (5,) ndarray
        Δ = [δ₁, δ₂, δ₃, ‖W‖, c₀] of (23).

    Returns
    -------
    dict
        ``lam, delta, x_bound, W_tilde_bound, Delta_tilde_bound, applies, reason``.

    Notes
    -----
    The formulas of :mod:`flnn_sym.derivation.lyapunov` (``theorem2_constants``), evaluated
    numerically: λ₂ = min{λ_min(Q)/λ_max(P), κ₁/λ_max(F⁻¹), κ₂/λ_max(Γ⁻¹)},
    δ₂ = ½κ₁‖W‖² + ½κ₂‖Δ‖² + ν, from V̇ <= −λ₂V + δ₂ for V of (28), assuming Δ̂ᵀΨ >= 0 and
    ‖f‖ <= η on the region.
    """
    values = dict(lam_min_Q=lam_min_Q, lam_max_P=lam_max_P, lam_min_P=lam_min_P,
                  kappa1=kappa1, kappa2=kappa2, nu=nu, lam_max_F_inv=lam_max_F_inv,
                  lam_min_F_inv=lam_min_F_inv, lam_max_Gamma_inv=lam_max_Gamma_inv,
                  lam_min_Gamma_inv=lam_min_Gamma_inv, W_norm=W_norm,
                  Delta_norm=float(np.linalg.norm(Delta)))
    out = _evaluate_formulas(Theorem.THM2, values)
    out["applies"] = out["lam"] > 0
    out["reason"] = "" if out["applies"] else "λ₂ is not positive"
    return out


@dataclass(frozen=True)
class _Common:
    """Fields shared by both certificates (see :class:`Theorem1Certificate`)."""

    label: str
    Q: np.ndarray
    P: np.ndarray
    F: np.ndarray
    lam_min_Q: float
    lam_max_P: float
    lam_min_P: float
    PB_norm: float
    lam_max_F_inv: float
    lam_min_F_inv: float
    c0: float
    m: float
    nu: float
    W: np.ndarray
    lam: float
    delta: float
    x_bound: float
    W_tilde_bound: float
    applies: bool
    reason: str


@dataclass(frozen=True)
class Theorem1Certificate(_Common):
    """Every constant of (18), ready to check along trajectories.

    Parameters
    ----------
    label : str
        ``paper`` (γ = 1, the scenario's Q), ``gamma`` (γ optimised), ``spectral`` (the
        paper's W and ε_N with ‖PB‖₂, γ optimised) or ``Q+gamma``.
    Q : (4, 4) ndarray
        The Q the bound uses (AᵀP + PA = −Q must hold for the controller's P).
    P : (4, 4) ndarray
        The controller's P (V of (13)).
    F : (N, N) ndarray
        The controller's F (V of (13)).
    lam_min_Q, lam_max_P, lam_min_P : float
        Outward-rounded, exactly proved eigenvalue bounds.
    PB_norm : float
        Upper bound on ‖PB‖_F.
    lam_max_F_inv, lam_min_F_inv : float
        Eigenvalue bounds of F⁻¹.
    c0, m : float
        c₀, m of (11).
    nu : float
        ν of (10).
    W : (N, 2) ndarray
        The ideal weights.
    lam, delta : float
        λ and δ of (18).
    x_bound, W_tilde_bound : float
        Ultimate bounds on ‖x‖ and ‖W̃‖.
    applies : bool
        λ_min(Q) > γ.
    reason : str
        Why not, in words.
    kappa : float
        κ of (12).
    gamma : float
        γ of the Young step.
    eps_N : float
        The bound on ‖f − Wᵀφ‖ on S: proved (``proof["eps_N"]``) or, without a proof,
        the maximum on the samples of S.
    fit : dict
        :meth:`WeightFit.summary`.
    proof : dict
        What is proved beyond the fit, by key: ``eps_N`` (:mod:`flnn_sym.proof.store`, a
        branch and bound over S) and ``certifiability`` (:mod:`flnn_sym.certify.certifiability`,
        whether any certificate of the form can close).
    scope : dict
        The set S the constants were proved on and its time domain
        (:func:`flnn_sym.verify.scope.scope_of`); empty outside :mod:`flnn_sym.verify`.

    Notes
    -----
    Built by :func:`theorem1_certificate`; :mod:`flnn_sym.verify` checks every claim in it.
    """

    kappa: float = 0.0
    gamma: float = 1.0
    eps_N: float = 0.0
    fit: dict = field(default_factory=dict)
    proof: dict = field(default_factory=dict)
    scope: dict = field(default_factory=dict)

    theorem = Theorem.THM1

    @property
    def W_norm(self) -> float:
        """float : ‖W‖_F."""
        return float(np.linalg.norm(self.W))

    def constants(self) -> dict:
        """Return every constant of (18) as a JSON-ready dict.

        Returns
        -------
        dict
            λ_min(Q), λ_max(P), λ_min(P), ‖PB‖, c₀, m, κ, ν, λ_max(F⁻¹), γ, ‖W‖, ε_N, λ, δ,
            the ultimate bounds and the fit.

        Notes
        -----
        The eigenvalue bounds are the outward-rounded ones the checks use.
        """
        return {"label": self.label, "gamma": self.gamma, "lam_min_Q": self.lam_min_Q,
                "lam_max_P": self.lam_max_P, "lam_min_P": self.lam_min_P,
                "PB_norm": self.PB_norm, "c0": self.c0, "m": self.m, "kappa": self.kappa,
                "nu": self.nu, "lam_max_F_inv": self.lam_max_F_inv,
                "lam_min_F_inv": self.lam_min_F_inv, "W_norm": self.W_norm,
                "eps_N": self.eps_N, "lam": self.lam, "delta": self.delta,
                "delta_over_lam": self.delta / self.lam if self.applies else None,
                "x_bound": self.x_bound if self.applies else None,
                "W_tilde_bound": self.W_tilde_bound if self.applies else None,
                "applies": self.applies, "reason": self.reason,
                "Q": [[float(v) for v in row] for row in self.Q], "fit": self.fit,
                **({"proof": self.proof} if self.proof else {})}


@dataclass(frozen=True)
class Theorem2Certificate(_Common):
    """Every constant of Theorem 2 (λ₂, δ₂ and (23)), ready to check along trajectories.

    Parameters
    ----------
    label : str
        ``paper`` (the scenario's Q) or ``Q`` (Q optimised).
    Q, P, F, lam_min_Q, lam_max_P, lam_min_P, PB_norm, lam_max_F_inv, lam_min_F_inv, c0, m,
    nu, W, lam, delta, x_bound, W_tilde_bound, applies, reason
        As in :class:`Theorem1Certificate` (λ, δ are λ₂, δ₂).
    kappa1, kappa2 : float
        κ₁ of (26), κ₂ of (27).
    Gamma : (5, 5) ndarray
        Γ of (27).
    lam_max_Gamma_inv, lam_min_Gamma_inv : float
        Eigenvalue bounds of Γ⁻¹.
    eta : (3,) ndarray
        δ₁, δ₂, δ₃ of (23).
    Delta : (5,) ndarray
        Δ = [δ₁, δ₂, δ₃, ‖W‖, c₀].
    Delta_tilde_bound : float
        Ultimate bound on ‖Δ̃‖.
    fit : dict
        :meth:`EtaFit.summary` (or the proof's summary when η is proved).
    proof : dict
        What is proved beyond the fit, by key: ``eta``
        (:func:`flnn_sym.certify.eta_bound.prove_eta`:
        η of (23) for every x, the stated time domain and the stated arms).
    scope : dict
        The set S the constants were proved on and its time domain
        (:func:`flnn_sym.verify.scope.scope_of`); empty outside :mod:`flnn_sym.verify`.

    Notes
    -----
    Built by :func:`theorem2_certificate`; :mod:`flnn_sym.verify` checks every claim in it.
    """

    kappa1: float = 0.0
    kappa2: float = 0.0
    Gamma: np.ndarray = field(default_factory=lambda: np.eye(DELTA_SIZE))
    lam_max_Gamma_inv: float = 0.0
    lam_min_Gamma_inv: float = 0.0
    eta: np.ndarray = field(default_factory=lambda: np.zeros(3))
    Delta: np.ndarray = field(default_factory=lambda: np.zeros(DELTA_SIZE))
    Delta_tilde_bound: float = 0.0
    fit: dict = field(default_factory=dict)
    proof: dict = field(default_factory=dict)
    scope: dict = field(default_factory=dict)

    theorem = Theorem.THM2

    @property
    def W_norm(self) -> float:
        """float : ‖W‖_F."""
        return float(np.linalg.norm(self.W))

    def constants(self) -> dict:
        """Return every constant of Theorem 2 as a JSON-ready dict.

        Returns
        -------
        dict
            λ_min(Q), λ_max(P), λ_min(P), ‖PB‖, c₀, m, κ₁, κ₂, ν, λ_max(F⁻¹), λ_max(Γ⁻¹),
            δ₁…δ₃, ‖Δ‖, λ₂, δ₂, the ultimate bounds and the fit.

        Notes
        -----
        W = 0 minimises δ₂ (it enters only through ½κ₁‖W‖² and ‖Δ‖²).
        """
        return {"label": self.label, "lam_min_Q": self.lam_min_Q,
                "lam_max_P": self.lam_max_P, "lam_min_P": self.lam_min_P,
                "PB_norm": self.PB_norm, "c0": self.c0, "m": self.m,
                "kappa1": self.kappa1, "kappa2": self.kappa2, "nu": self.nu,
                "lam_max_F_inv": self.lam_max_F_inv, "lam_min_F_inv": self.lam_min_F_inv,
                "lam_max_Gamma_inv": self.lam_max_Gamma_inv,
                "lam_min_Gamma_inv": self.lam_min_Gamma_inv, "W_norm": self.W_norm,
                "eta": [float(v) for v in self.eta],
                "Delta": [float(v) for v in self.Delta],
                "Delta_norm": float(np.linalg.norm(self.Delta)), "lam": self.lam,
                "delta": self.delta, "delta_over_lam": self.delta / self.lam,
                "x_bound": self.x_bound, "W_tilde_bound": self.W_tilde_bound,
                "Delta_tilde_bound": self.Delta_tilde_bound, "applies": self.applies,
                "reason": self.reason, "Q": [[float(v) for v in row] for row in self.Q],
                "fit": self.fit, **({"proof": self.proof} if self.proof else {})}


def _state_matrix(kp: float, kv: float) -> np.ndarray:
    """A of (9) for the gains (exact floats: 0, 1, −k_p, −k_v)."""
    I = np.eye(2)
    return np.block([[np.zeros((2, 2)), I], [-kp * I, -kv * I]])


def _matrix_constants(Q: np.ndarray, P: np.ndarray, F: np.ndarray, *, kp: float,
                      kv: float) -> dict:
    """The outward-rounded constants of the matrices; λ_min(Q) for the Q the stored P solves
    exactly (:func:`flnn_sym.proof.exact.lyapunov_rhs`), not only for the Q it was computed from."""
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    lam_min_Q, _ = exact.eigenvalue_bounds(Q)
    lam_min_Q = exact.lower_eigenvalue_bound(exact.lyapunov_rhs(_state_matrix(kp, kv), P),
                                             lam_min_Q)
    lam_min_P, lam_max_P = exact.eigenvalue_bounds(P)
    lam_min_F_inv, lam_max_F_inv = exact.inverse_eigenvalue_bounds(F)
    return {"lam_min_Q": lam_min_Q, "lam_max_P": lam_max_P, "lam_min_P": lam_min_P,
            "PB_norm": exact.frobenius_upper(P @ B), "lam_max_F_inv": lam_max_F_inv,
            "lam_min_F_inv": lam_min_F_inv}


def theorem1_certificate(*, design: ControllerDesign, Q: np.ndarray, fit: WeightFit,
                         gamma: float, label: str, eps_N: float | None = None,
                         proof: dict | None = None, spectral: bool = False
                         ) -> Theorem1Certificate:
    """Assemble the certificate of Theorem 1 for ``design`` from a weight fit.

    Parameters
    ----------
    design : ControllerDesign
        The controller (P, F, c₀, m, κ, ν).
    Q : (4, 4) ndarray
        The Q of the bound (normally the one P was solved for).
    fit : WeightFit
        W and ε_N.
    gamma : float
        γ of the Young step.
    label : str
        Name of this certificate.
    eps_N : float or None
        ε_N to use instead of the fit's (sampled) one: a proved bound for ``fit.W``.
    proof : dict or None
        What is proved beyond the fit (see :class:`Theorem1Certificate`).
    spectral : bool
        Bound the ε-step xᵀPBε <= ‖x‖‖PB‖ε_N with the spectral ‖PB‖₂ (the sharper
        analysis) instead of the paper's Frobenius ‖PB‖_F; both are proved exactly.

    Returns
    -------
    Theorem1Certificate
        All constants of (18).

    Notes
    -----
    Nothing here checks that P solves AᵀP + PA = −Q: :mod:`flnn_sym.verify` does, at every
    sample, so that a certificate for a different Q is caught rather than silently fixed.
    """
    mats = _matrix_constants(Q, design.P, design.F, kp=design.kp, kv=design.kv)
    proof = dict(proof or {})
    if spectral:
        B = np.vstack([np.zeros((2, 2)), np.eye(2)])
        mats["PB_norm"] = exact.spectral_upper(design.P @ B)
        proof["PB_norm"] = {"status": "proved", "direction": "upper", "kind": "spectral",
                            "method": "exact: PB_norm^2 I - (PB)^T PB is positive definite "
                                      "(Sylvester, flnn_sym.proof.exact), so PB_norm > ||PB||_2"}
    eps_N = fit.eps_N if eps_N is None else float(eps_N)
    numbers = theorem1_numbers(c0=design.c0, kappa=design.kappa, nu=design.nu,
                               W_norm=fit.W_norm, eps_N=eps_N, gamma=gamma, **mats)
    return Theorem1Certificate(label=label, Q=np.array(Q, dtype=float), P=design.P,
                               F=design.F, c0=design.c0, m=design.m, nu=design.nu,
                               W=fit.W, lam=numbers["lam"], delta=numbers["delta"],
                               x_bound=numbers["x_bound"],
                               W_tilde_bound=numbers["W_tilde_bound"],
                               applies=numbers["applies"], reason=numbers["reason"],
                               kappa=design.kappa, gamma=float(gamma), eps_N=eps_N,
                               fit=fit.summary(), proof=proof, **mats)


def theorem2_certificate(*, design: ControllerDesign, Q: np.ndarray, fit: EtaFit,
                         label: str, proof: dict | None = None) -> Theorem2Certificate:
    """Assemble the certificate of Theorem 2 for ``design`` from an η fit.

    Parameters
    ----------
    design : ControllerDesign
        The controller (P, F, Γ, c₀, m, κ₁, κ₂, ν).
    Q : (4, 4) ndarray
        The Q of the bound.
    fit : EtaFit or EtaBound
        δ₁, δ₂, δ₃ of (23): fitted on samples, or proved
        (:class:`flnn_sym.certify.eta_bound.EtaBound`).
    label : str
        Name of this certificate.
    proof : dict or None
        What is proved beyond the fit (see :class:`Theorem2Certificate`).

    Returns
    -------
    Theorem2Certificate
        λ₂, δ₂ and the ultimate bounds, with W = 0.

    Notes
    -----
    The proof of Theorem 2 holds for every W (ε = f − Wᵀφ is bounded by η + ‖W‖‖φ‖, which
    the robust term covers), and δ₂ grows with ‖W‖, so W = 0 gives the smallest bound.
    """
    mats = _matrix_constants(Q, design.P, design.F, kp=design.kp, kv=design.kv)
    lam_min_G_inv, lam_max_G_inv = exact.inverse_eigenvalue_bounds(design.Gamma)
    W = np.zeros((design.flnn.neurons, 2))
    Delta = np.array([*fit.eta, 0.0, design.c0])
    numbers = theorem2_numbers(
        lam_min_Q=mats["lam_min_Q"], lam_max_P=mats["lam_max_P"],
        lam_min_P=mats["lam_min_P"], kappa1=design.kappa1, kappa2=design.kappa2,
        nu=design.nu, lam_max_F_inv=mats["lam_max_F_inv"],
        lam_min_F_inv=mats["lam_min_F_inv"], lam_max_Gamma_inv=lam_max_G_inv,
        lam_min_Gamma_inv=lam_min_G_inv, W_norm=0.0, Delta=Delta)
    return Theorem2Certificate(
        label=label, Q=np.array(Q, dtype=float), P=design.P, F=design.F, c0=design.c0,
        m=design.m, nu=design.nu, W=W, lam=numbers["lam"], delta=numbers["delta"],
        x_bound=numbers["x_bound"], W_tilde_bound=numbers["W_tilde_bound"],
        applies=numbers["applies"], reason=numbers["reason"], kappa1=design.kappa1,
        kappa2=design.kappa2, Gamma=design.Gamma, lam_max_Gamma_inv=lam_max_G_inv,
        lam_min_Gamma_inv=lam_min_G_inv, eta=fit.eta, Delta=Delta,
        Delta_tilde_bound=numbers["Delta_tilde_bound"], fit=fit.summary(),
        proof=dict(proof or {}), **mats)


# --------------------------------------------------------------------------- tightening
def _thm1_bound_front(front: list[WeightFit], *, lam_min_Q: float, lam_max_P: float,
                      lam_min_P: float, PB_norm: float, kappa: float, nu: float, c0: float,
                      lam_max_F_inv: float, gamma: float) -> tuple[float, int]:
    best, best_j = math.inf, -1
    lam = min((lam_min_Q - gamma) / lam_max_P, kappa / lam_max_F_inv)
    if lam <= 0:
        return math.inf, -1
    for j, fit in enumerate(front):
        delta = 0.5 * kappa * fit.W_norm**2 + PB_norm**2 * fit.eps_N**2 / (2 * gamma) + nu * c0
        bound = math.sqrt(2 * delta / (lam * lam_min_P))
        if bound < best:
            best, best_j = bound, j
    return best, best_j


def optimise_gamma(front: list[WeightFit], *, lam_min_Q: float, lam_max_P: float,
                   lam_min_P: float, PB_norm: float, kappa: float, nu: float, c0: float,
                   lam_max_F_inv: float) -> tuple[float, int]:
    """γ of the generalised Young step minimising the ultimate bound on ‖x‖.

    Parameters
    ----------
    front : list of WeightFit
        The ‖W‖–ε_N trade-off (:func:`pareto_front`).
    lam_min_Q, lam_max_P, lam_min_P, PB_norm, kappa, nu, c0, lam_max_F_inv : float
        The other constants of (18).

    Returns
    -------
    gamma : float
        The minimiser over (0, λ_min(Q)).
    index : int
        The fit of ``front`` that attains it.

    Notes
    -----
    ‖x‖‖PB‖ε_N <= (γ/2)‖x‖² + ‖PB‖²ε_N²/(2γ) for every γ > 0 (AM–GM), so
    λ(γ) = min{(λ_min(Q) − γ)/λ_max(P), κ/λ_max(F⁻¹)} and δ(γ) = ½κ‖W‖² + ‖PB‖²ε_N²/(2γ) +
    νc₀ give a sound bound √(2δ/(λλ_min(P))) for each γ; the paper's is γ = 1. A bounded
    scalar search (deterministic) over log γ.
    """
    kw = {"lam_min_Q": lam_min_Q, "lam_max_P": lam_max_P, "lam_min_P": lam_min_P,
          "PB_norm": PB_norm, "kappa": kappa, "nu": nu, "c0": c0,
          "lam_max_F_inv": lam_max_F_inv}

    def objective(log_gamma: float) -> float:
        return _thm1_bound_front(front, gamma=math.exp(log_gamma), **kw)[0]

    grid = np.linspace(math.log(lam_min_Q) - 8, math.log(lam_min_Q) - 1e-9, 200)
    values = [objective(g) for g in grid]
    i = int(np.argmin(values))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    res = minimize_scalar(objective, bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-10})
    log_gamma = float(res.x) if res.fun <= values[i] else float(grid[i])
    gamma = math.exp(log_gamma)
    return gamma, _thm1_bound_front(front, gamma=gamma, **kw)[1]


def _kron_Q(params: np.ndarray, A1: np.ndarray, PB_target: float) -> tuple[np.ndarray, ...]:
    """Q₁ ⊗ I₂ from (b, c), scaled so that ‖PB‖_F equals ``PB_target``; P₁ ⊗ I₂ with it."""
    b, c = params
    L = np.array([[1.0, 0.0], [c, math.exp(b)]])
    Q1 = L @ L.T
    P1 = solve_lyapunov(A1, Q1)
    scale = PB_target / (math.sqrt(2.0) * np.linalg.norm(P1[:, 1]))
    return np.kron(Q1 * scale, np.eye(2)), np.kron(P1 * scale, np.eye(2))


def optimise_Q(scenario: Scenario, design: ControllerDesign, *, theorem: Theorem,
               front: list[WeightFit] | None = None, delta2: float = 0.0) -> dict:
    """Q (hence P) minimising the guaranteed ultimate bound on ‖x‖ at fixed ‖PB‖_F.

    Parameters
    ----------
    scenario : Scenario
        Gains k_p, k_v and the scenario's Q (the starting point and ‖PB‖_F).
    design : ControllerDesign
        κ, ν, c₀, F (and κ₁, κ₂, Γ).
    theorem : Theorem
        ``thm1`` (with γ optimised over ``front`` at every Q) or ``thm2``.
    front : list of WeightFit or None
        The ‖W‖–ε_N trade-off (``thm1`` only).
    delta2 : float
        δ₂ of Theorem 2 (``thm2`` only; it does not depend on Q).

    Returns
    -------
    dict
        ``Q, P, gamma, index (the fit), bound`` of the optimum, and ``paper_bound``.

    Notes
    -----
    Scaling Q by α > 1 scales P and with it the adaptation and robust gains, and the bound
    falls without limit in α (for Theorem 1 towards √(‖PB‖²ε_N²/(γλλ_min(P))), for Theorem 2
    as 1/√α), so the search fixes ‖PB‖_F at the scenario's value: it changes the shape of Q,
    not the gains. A = A₁ ⊗ I₂ for two identical joints and the bound depends on Q only
    through eigenvalues, so Q = Q₁ ⊗ I₂ with Q₁ = LLᵀ, L = [[1, 0], [c, e^b]], searched by
    Nelder–Mead from the scenario's Q (deterministic). The final Q is re-solved and certified
    by the caller with the project's Lyapunov solver.
    """
    A, _ = state_matrices(scenario.gains)
    A1 = np.array([[0.0, 1.0], [-scenario.gains.kp, -scenario.gains.kv]])
    base = lyapunov_design(scenario)
    PB_target = base.PB_norm
    lam_min_F_inv, lam_max_F_inv = exact.inverse_eigenvalue_bounds(design.F)
    lam_min_G_inv, lam_max_G_inv = exact.inverse_eigenvalue_bounds(design.Gamma)

    def bound_of(Q: np.ndarray, P: np.ndarray) -> tuple[float, float, int]:
        eq = np.linalg.eigvalsh(Q)
        ep = np.linalg.eigvalsh(P)
        if theorem == Theorem.THM1:
            kw = {"lam_min_Q": float(eq[0]), "lam_max_P": float(ep[-1]),
                  "lam_min_P": float(ep[0]),
                  "PB_norm": float(np.linalg.norm(P @ np.vstack([np.zeros((2, 2)),
                                                                 np.eye(2)]))),
                  "kappa": design.kappa, "nu": design.nu, "c0": design.c0,
                  "lam_max_F_inv": lam_max_F_inv}
            gamma, j = optimise_gamma(front, **kw)
            return _thm1_bound_front(front, gamma=gamma, **kw)[0], gamma, j
        lam = min(float(eq[0]) / float(ep[-1]), design.kappa1 / lam_max_F_inv,
                  design.kappa2 / lam_max_G_inv)
        return math.sqrt(2 * delta2 / (lam * float(ep[0]))), 0.0, -1

    paper_bound = bound_of(base.Q, base.P)[0]
    Q0 = base.Q[::2, ::2]
    L0 = np.linalg.cholesky(Q0 / Q0[0, 0])
    x0 = np.array([math.log(L0[1, 1]), L0[1, 0]])

    def objective(params: np.ndarray) -> float:
        if not np.all(np.isfinite(params)) or abs(params[0]) > 20 or abs(params[1]) > 1e3:
            return math.inf
        Q, P = _kron_Q(params, A1, PB_target)
        return bound_of(Q, P)[0]

    res = minimize(objective, x0, method="Nelder-Mead",
                   options={"xatol": 1e-7, "fatol": 1e-10, "maxiter": 600})
    params = res.x if res.fun < objective(x0) else x0
    Q, _ = _kron_Q(params, A1, PB_target)
    Q = 0.5 * (Q + Q.T)
    P = lyapunov_design(scenario, Q=Q).P
    bound, gamma, j = bound_of(Q, P)
    return {"Q": Q, "P": P, "gamma": gamma, "index": j, "bound": bound,
            "paper_bound": paper_bound, "PB_norm": PB_target,
            "nelder_mead": {"iterations": int(res.nit), "success": bool(res.success)}}


# --------------------------------------------------------------------------- closure
def closure_extent(*, P: np.ndarray, level: Fraction, x_box: np.ndarray) -> dict:
    """Whether the projection on x of {V <= level} lies inside the x-box, decided exactly.

    Parameters
    ----------
    P : (4, 4) ndarray
        The P of V = ½xᵀPx + (terms >= 0 in the weights).
    level : Fraction
        The level max(V(0), δ/λ), exact.
    x_box : (4,) ndarray
        Half-widths of the x-box of S.

    Returns
    -------
    dict
        ``inside`` (bool), ``extent`` (4 floats: √(2·level·(P⁻¹)_ii), the largest |x_i| on
        the region), ``x_box``, ``worst_axis`` and its ``ratio`` extent/x_box.

    Notes
    -----
    The weight terms of V are >= 0 and vanish at W̃ = 0 (Δ̃ = 0), so the projection is the
    ellipsoid xᵀPx <= 2·level, whose extent along axis i is √(2·level·(P⁻¹)_ii); the test
    2·level·(P⁻¹)_ii <= x_box_i² is done in exact rational arithmetic.
    """
    P_inv = exact.solve(P, np.eye(4)).to_list()
    squared = [2 * level * exact.as_fraction(P_inv[i][i]) for i in range(4)]
    inside = all(sq <= Fraction(float(b)) ** 2 for sq, b in zip(squared, x_box, strict=True))
    extent = [math.sqrt(float(sq)) for sq in squared]
    ratios = [e / float(b) for e, b in zip(extent, x_box, strict=True)]
    worst = int(np.argmax(ratios))
    return {"inside": bool(inside), "extent": extent,
            "x_box": [float(v) for v in x_box], "worst_axis": worst,
            "ratio": ratios[worst]}


def exact_level(*, x0: np.ndarray, P: np.ndarray, W_tilde0: np.ndarray, F: np.ndarray,
                Delta_tilde0: np.ndarray | None = None, Gamma: np.ndarray | None = None,
                delta: float, lam: float) -> tuple[Fraction, Fraction]:
    """V(0) and δ/λ in exact rational arithmetic.

    Parameters
    ----------
    x0 : (4,) ndarray
        x(0).
    P : (4, 4) ndarray
        P.
    W_tilde0 : (N, 2) ndarray
        W − Ŵ(0).
    F : (N, N) ndarray
        F.
    Delta_tilde0 : (5,) ndarray or None
        Δ − Δ̂(0) (Theorem 2).
    Gamma : (5, 5) ndarray or None
        Γ (Theorem 2).
    delta, lam : float
        δ and λ of the certificate.

    Returns
    -------
    V0, ratio : Fraction
        V(0) of (13)/(28) and δ/λ.

    Notes
    -----
    Feeds :func:`closure_extent`.
    """
    V0 = exact.quadratic_form(x0, P) / 2
    V0 += exact.trace_form_inverse(W_tilde0, F) / 2
    if Delta_tilde0 is not None:
        V0 += exact.trace_form_inverse(np.asarray(Delta_tilde0).reshape(-1, 1), Gamma) / 2
    return V0, Fraction(float(delta)) / Fraction(float(lam))
