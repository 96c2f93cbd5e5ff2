"""Samples of the set S of the certificates, with the model error f and the features φ.

:func:`sample_set` samples S = [0, t_final] × {|x_i| <= x_box_i} × uncertainty box ×
disturbance range (the scenario's ``[verify]`` section) with scrambled Sobol points, the
corners of the x-box and of the arm box, and the states visited by simulations, and
evaluates the true model error f of (5) and the FLNN features φ there
(:func:`model_error_function`). f is affine in the disturbance amplitude d, so ‖f − Wᵀφ‖ and
‖f‖ are convex in d and their maxima over the disturbance range sit at its corners: every
point is evaluated at every corner, which covers the whole range exactly. :func:`join_runs`
adds the in-S states of more runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.stats import qmc

from ..caches import cached
from ..design.controller import ControllerDesign, controller_functions
from ..design.theorem import Theorem
from ..scenario import PARAM_NAMES, Scenario
from ..trajectory import trajectory_function

__all__ = [
    "SOURCES",
    "NESTED_SCALES",
    "CORNER_TIMES",
    "EVAL_BLOCK",
    "SampleSet",
    "model_error_function",
    "sample_set",
    "join_runs",
]

SOURCES = ("sobol", "corner", "run", "search")
"""Where a sample of S comes from: scrambled Sobol points, corners of the boxes, simulations,
local maximisation of the fit's residual (:func:`flnn_sym.certify.worst_case.search_worst`)."""

NESTED_SCALES = (1.0, 0.25, 0.0625, 0.015625)
"""The x-box is sampled at these scales (``verify.samples`` Sobol points each): S is a 9-D
set, and a single Sobol set in the whole box puts few points near x = 0, where the runs
spend most of their time and where η(‖x‖) of (23) is smallest."""

CORNER_TIMES = 64
"""Times (uniform on [0, t_final]) at which every corner of the x-box and arm box is sampled."""

EVAL_BLOCK = 65536
"""Samples per call of the mapped model-error function (bounds the memory of one call)."""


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

