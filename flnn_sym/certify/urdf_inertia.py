"""Proved bounds on the eigenvalues of a URDF arm's M over a box of joint coordinates and of the
parameter box: m and c₀ of eq. (11) for :mod:`flnn_sym.model.urdf`.

M is linear and non-decreasing in p (per-link scale factors), so the parameter box enters by
its corners; the configuration box is bisected best-first, each box's M enclosed in affine
arithmetic (:mod:`flnn_sym.proof.sx_intervals`) and its extreme eigenvalues bounded by an
interval Cholesky test.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model.base import ModelError, RobotModel
from ..model.urdf import BOUND_RTOL
from ..proof.intervals import Interval, up
from ..proof.sx_intervals import _AffineOps, _run_sx
from .inertia import Extreme, InertiaBounds

__all__ = ["eigen_bounds", "urdf_inertia_bounds"]


# --------------------------------------------------------------------------- eigenvalue bounds
def _verified_pd(A: np.ndarray, shift: np.ndarray, diagonal: np.ndarray) -> np.ndarray:
    """True where A − shift·I − diag(diagonal) (exact floats) is positive definite.

    Interval Cholesky: the exact pivots of the matrix lie in the outward-rounded intervals,
    so positive lower ends prove every pivot positive.
    """
    K, n, _ = A.shape
    L = [[None] * n for _ in range(n)]
    ok = np.ones(K, dtype=bool)
    for j in range(n):
        d = Interval.point(A[:, j, j]) - (Interval.point(shift) + Interval.point(diagonal[:, j]))
        for k in range(j):
            d = d - L[j][k].square()
        ok &= d.lo > 0
        d = Interval(np.where(ok, d.lo, 1.0), np.where(ok, d.hi, 1.0))
        L[j][j] = d.sqrt()
        for i in range(j + 1, n):
            v = Interval.point(A[:, i, j])
            for k in range(j):
                v = v - L[i][k] * L[j][k]
            L[i][j] = v / L[j][j]
    return ok


def _lambda_min_lower(A: np.ndarray, diagonal: np.ndarray) -> np.ndarray:
    """Rigorous lower bounds on λ_min(A − diag(diagonal)), A symmetric floats (K, n, n)."""
    n = A.shape[1]
    approx = A - diagonal[:, :, None] * np.eye(n)
    lam = np.linalg.eigvalsh(approx)[:, 0]
    scale = np.max(np.abs(approx), axis=(1, 2)) * n
    out = np.full(lam.shape, -np.inf)
    todo = np.ones(lam.shape, dtype=bool)
    for tau in (2.0**-40, 2.0**-30, 2.0**-20):
        shift = lam - tau * scale - 1e-300
        ok = todo & _verified_pd(A, shift, diagonal)
        out = np.where(ok, shift, out)
        todo &= ~ok
        if not todo.any():
            break
    return out


@dataclass(frozen=True)
class _Bounds:
    lam_min: np.ndarray      # rigorous lower bound of λ_min over each box
    lam_max: np.ndarray      # rigorous upper bound of λ_max over each box
    split: np.ndarray        # per box, the coordinate (index into the box) to bisect


def _box_eigen_bounds(M: ca.Function, lower: np.ndarray, upper: np.ndarray,
                      max_vertices: int = 256) -> _Bounds:
    """Rigorous λ_min lower and λ_max upper bounds of M over each box (rows of lower/upper).

    M(x) = M₀ + Σ_k ε_k A_k + E with |E| ≤ e (affine forms); λ_min is concave and λ_max
    convex in ε, so their extremes over ε ∈ [−1, 1]^d sit at vertices; each vertex matrix
    is formed in floats (its rounding bounded entrywise by P together with E). With
    Δ = diag(Σ_j P_ij t_j/t_i) for a positive t, −Δ ⪯ M(x) − V(ε) ⪯ Δ, so
    λ_min(M(x)) ≥ min_v λ_min(V_v − Δ) and λ_max(M(x)) ≤ max_v λ_max(V_v + Δ), each
    verified by interval Cholesky; t = 1 and t along M₀'s extreme eigenvector (loss about
    vᵀPv) are both tried (each sharper than Weyl's ‖P‖∞).
    Beyond ``max_vertices`` vertices, M₀ alone with Σ|A_k| moved into E.
    """
    ops = _AffineOps(lower, upper)
    forms = _run_sx(M, ops)[0]
    sp_out = M.sparsity_out(0)
    n = sp_out.size1()
    B, d = lower.shape[0], len(ops.varying)
    c = np.zeros((B, n, n))
    a = np.zeros((B, d, n, n))
    e = np.zeros((B, n, n))
    rows, cols = sp_out.get_triplet()
    sensitivity = np.zeros((B, d))
    for f, r, col in zip(forms, rows, cols, strict=True):
        c[:, r, col] = f.c
        a[:, :, r, col] = f.a
        e[:, r, col] = f.e
        sensitivity += np.abs(f.a) + f.weights()
    # bisect where the forms vary most: |a_k| plus the share of the error radius that the
    # arithmetic attributes to coordinate k (a heuristic; no bound uses it)
    split = ops.varying[np.argmax(sensitivity, axis=1)] if d else np.zeros(B, dtype=int)
    absolute = up(np.abs(c) + np.sum(np.abs(a), axis=1))
    if 2**d > max_vertices:
        e = up(e + np.sum(np.abs(a), axis=1))
        a = np.zeros((B, 0, n, n))
        d = 0
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=d))).reshape(-1, d)
    V = c[:, None] + np.einsum("vd,bdij->bvij", signs, a)
    rounding = up(2.0**-50 * (d + 1) * absolute)
    P = up(e + rounding)                           # |M(x) − V(ε)| ≤ P entrywise
    # for symmetric E with |E| ≤ P and any t > 0: xᵀEx ≥ −Σ_ij P_ij|x_i||x_j| ≥
    # −Σ_i x_i² Σ_j P_ij t_j/t_i (by 2|x_i||x_j| ≤ x_i² t_j/t_i + x_j² t_i/t_j), so
    # −Δ(t) ⪯ M(x) − V(ε) ⪯ Δ(t) with Δ(t) = diag(Σ_j P_ij t_j/t_i). Two t, the better
    # bound kept: t = 1 (row sums) and the modulus of M₀'s extreme eigenvector v (floored at
    # 0.1 of its largest entry), for which vᵀΔ(t)v ≈ vᵀPv, the least first-order loss.
    _, vectors = np.linalg.eigh(np.where(np.isfinite(c), c, 0.0))
    flat = V.reshape(-1, n, n)
    bound = {"min": np.full(B, -np.inf), "max": np.full(B, np.inf)}
    for (end, column), floor in itertools.product((("min", 0), ("max", -1)), (1.0, 0.1)):
        t = np.abs(vectors[:, :, column])
        t = np.maximum(t, floor * np.max(t, axis=1, keepdims=True))
        ratio = up(t[:, None, :] / np.nextafter(t[:, :, None], 0.0))        # ≥ t_j / t_i
        shift = up(np.sum(up(P * ratio), axis=2))
        bad = ~np.all(np.isfinite(shift), axis=1)
        per_vertex = np.repeat(np.where(bad[:, None], 0.0, shift), V.shape[1], axis=0)
        if end == "min":
            v = np.min(_lambda_min_lower(flat, per_vertex).reshape(B, -1), axis=1)
            bound[end] = np.maximum(bound[end], np.where(bad, -np.inf, v))
        else:
            v = np.max(-_lambda_min_lower(-flat, per_vertex).reshape(B, -1), axis=1)
            bound[end] = np.minimum(bound[end], np.where(bad, np.inf, v))
    return _Bounds(bound["min"], bound["max"], split)


def eigen_bounds(M: ca.Function, lower, upper, *, rtol: float = BOUND_RTOL,
                 max_boxes: int = 20_000, batch: int = 256) -> tuple[Extreme, Extreme]:
    """Prove min λ_min(M) and max λ_max(M) over a box by branch and bound.

    Parameters
    ----------
    M : casadi.Function
        An SX function ``M(x) -> (n, n)`` symmetric (of one input vector x).
    lower, upper : (d,) array_like
        The box of x.
    rtol : float
        Stop when (certified − attained) ≤ rtol·|attained|.
    max_boxes : int
        Budget of boxes per extreme; the bounds are sound whatever it is.
    batch : int
        Boxes split per round (evaluated together).

    Returns
    -------
    (Extreme, Extreme)
        max −λ_min(M) (so ``-certified`` is a proved lower bound on λ_min) and
        max λ_max(M), each with the attained value and its point.

    Notes
    -----
    On each box the entries of M are affine forms (:func:`evaluate_sx_intervals`' affine
    arithmetic); λ_min is concave and λ_max convex in the forms' shared symbols, so their
    extremes over the box of symbols are at its vertices: the vertex matrices' eigenvalues
    are verified by interval Cholesky and the forms' error radii enter by Weyl's inequality.
    The enclosure is of second order in the box width, so the gap closes quickly. Best
    first: the boxes with the weakest bounds are bisected along their widest coordinate
    (relative to the root box); boxes already within the gap are set aside with their
    bound, which stays part of the certified value.
    """
    lower = np.asarray(lower, dtype=float).reshape(-1)
    upper = np.asarray(upper, dtype=float).reshape(-1)
    return (_certify(M, lower, upper, "min", rtol, max_boxes, batch),
            _certify(M, lower, upper, "max", rtol, max_boxes, batch))


def _point_eigs(M: ca.Function, X: np.ndarray) -> np.ndarray:
    n = M.size1_out(0)
    flat = np.asarray(M.map(X.shape[0])(X.T))          # (n, B·n): the B matrices side by side
    mats = flat.reshape(n, X.shape[0], n).transpose(1, 0, 2)
    return np.linalg.eigvalsh(0.5 * (mats + np.transpose(mats, (0, 2, 1))))


def _certify(M, lower, upper, sense, rtol, max_boxes, batch) -> Extreme:
    sign = -1.0 if sense == "min" else 1.0

    def bound(lo, hi):
        b = _box_eigen_bounds(M, lo, hi)
        return (-b.lam_min if sense == "min" else b.lam_max), b.split

    def value(X):
        eig = _point_eigs(M, X)
        return sign * (eig[:, 0] if sense == "min" else eig[:, -1])

    lo, hi = lower[None].copy(), upper[None].copy()
    U, S = bound(lo, hi)
    centre = 0.5 * (lo + hi)
    start = np.vstack([centre, lo, hi])
    v = value(start)
    best, best_x = float(np.max(v)), start[int(np.argmax(v))].copy()
    set_aside = -np.inf
    boxes = 1
    while True:
        threshold = best + rtol * max(abs(best), 1e-300)
        top = max(float(np.max(U)) if U.size else -np.inf, set_aside)
        done = top <= threshold
        if done or boxes >= max_boxes or U.size == 0:
            return Extreme(certified=top, sampled=best, argmax=tuple(float(x) for x in best_x),
                           boxes=boxes, converged=bool(done))
        keep = U > threshold
        if not keep.all():
            set_aside = max(set_aside, float(np.max(U[~keep])))
            lo, hi, U, S = lo[keep], hi[keep], U[keep], S[keep]
        take = np.argsort(-U)[:min(batch, (max_boxes - boxes + 1) // 2, U.size)]
        rest = np.setdiff1d(np.arange(U.size), take)
        plo, phi = lo[take], hi[take]
        k = S[take]
        mid = 0.5 * (plo[np.arange(len(k)), k] + phi[np.arange(len(k)), k])
        left_hi, right_lo = phi.copy(), plo.copy()
        left_hi[np.arange(len(k)), k] = mid
        right_lo[np.arange(len(k)), k] = mid
        clo, chi = np.vstack([plo, right_lo]), np.vstack([left_hi, phi])
        cU, cS = bound(clo, chi)
        boxes += clo.shape[0]
        centres = 0.5 * (clo + chi)
        v = value(centres)
        if float(np.max(v)) > best:
            best, best_x = float(np.max(v)), centres[int(np.argmax(v))].copy()
        lo, hi = np.vstack([lo[rest], clo]), np.vstack([hi[rest], chi])
        U, S = np.concatenate([U[rest], cU]), np.concatenate([S[rest], cS])


def _configuration_function(model: RobotModel, p: np.ndarray) -> ca.Function:
    """M as a function of the configuration coordinates alone, at the parameter values p."""
    x = ca.SX.sym("x", len(model.configuration))
    q = ca.SX.zeros(model.n)
    for k, i in enumerate(model.configuration):
        q[i] = x[k]
    M = model.functions.M(q, ca.DM(p))
    return ca.Function(f"{model.functions.M.name()}_conf", [x], [M])


def _configuration_box(model: RobotModel, q_lower, q_upper):
    conf = list(model.configuration)
    lo = np.array([-math.pi if model.joint_types[i] == "revolute" else -math.inf
                   for i in conf])
    hi = -lo
    if q_lower is not None:
        lo = np.asarray(q_lower, dtype=float).reshape(-1)[conf]
    if q_upper is not None:
        hi = np.asarray(q_upper, dtype=float).reshape(-1)[conf]
    for k, i in enumerate(conf):
        if not (math.isfinite(lo[k]) and math.isfinite(hi[k]) and lo[k] <= hi[k]):
            raise ModelError(f"q range of joint {model.joints[i]}: must be finite with lower "
                             f"<= upper (a prismatic joint needs its limits), got "
                             f"[{lo[k]:g}, {hi[k]:g}]")
    return lo, hi


def urdf_inertia_bounds(model: RobotModel, lower=None, upper=None, *, q_lower=None,
                        q_upper=None, rtol: float = BOUND_RTOL,
                        max_boxes: int = 20_000) -> InertiaBounds:
    """Proved bounds on λ(M), m and c₀ of eq. (11) over the configuration and a box of p.

    Parameters
    ----------
    model : RobotModel
        A model from :func:`urdf_model`.
    lower, upper : sequence of float or None
        The parameter box (each scale factor > 0); None: the default parameters.
    q_lower, q_upper : sequence of float or None
        Ranges of all n joint coordinates (only the configuration ones are used); None:
        [−π, π] for a revolute joint (all angles: M is 2π-periodic); a prismatic joint
        needs its range.
    rtol : float
        Relative gap of the branch and bound.
    max_boxes : int
        Box budget of each extreme.

    Returns
    -------
    InertiaBounds
        ``lam_min_M`` (max −λ_min), ``lam_max_M``, m = 1/max λ_max(M) (rounded down) and
        c₀ = √n · max(|1 − 1/λ_lo|, |1 − 1/λ_hi|) (rounded up) ≥ ‖I − M⁻¹‖_F, with
        ``frobenius_sq`` holding c₀² and the largest ‖I − M⁻¹‖_F² at the attained points.

    Raises
    ------
    ModelError
        A box that is not positive, finite and ordered; a q range that is not finite.

    Notes
    -----
    M = Σ_j p_j M_j(q) with every M_j ⪰ 0 (module docstring), so over the box of p the
    smallest λ_min is at the lower corner and the largest λ_max at the upper corner; the
    branch and bound (:func:`eigen_bounds`) then runs over the configuration coordinates
    only. ‖I − M⁻¹‖_F² = Σ(1 − 1/λ_i)² ≤ n·max over [λ_lo, λ_hi] of (1 − 1/λ)², at an end.
    """
    p_lo = np.asarray(model.default_params if lower is None else lower, dtype=float)
    p_hi = np.asarray(model.default_params if upper is None else upper, dtype=float)
    if p_lo.shape == p_hi.shape and (np.any(p_lo <= 0) or np.any(p_hi < p_lo)):
        raise ModelError("parameter box: scale factors must satisfy 0 < lower <= upper")
    p_lo, p_hi = model.params(p_lo), model.params(p_hi)
    q_lo, q_hi = _configuration_box(model, q_lower, q_upper)
    if not model.configuration:         # M constant: one box of no coordinates
        q_lo, q_hi = np.zeros(0), np.zeros(0)
    lam_min = _certify(_configuration_function(model, p_lo), q_lo, q_hi, "min", rtol,
                       max_boxes, 256)
    lam_max = _certify(_configuration_function(model, p_hi), q_lo, q_hi, "max", rtol,
                       max_boxes, 256)
    lo_cert, hi_cert = -lam_min.certified, lam_max.certified
    n = model.n
    if lo_cert > 0 and math.isfinite(hi_cert):
        worst = max(abs(1 - 1 / lo_cert), abs(1 - 1 / hi_cert))
        c0 = math.nextafter(math.nextafter(math.sqrt(n), math.inf) * math.nextafter(
            worst * (1 + 2**-50), math.inf), math.inf)
        m = math.nextafter(1.0 / hi_cert, 0.0)
    else:
        c0, m = math.inf, 0.0
    samples = [np.asarray(lam_min.argmax), np.asarray(lam_max.argmax)]
    frob = 0.0
    for x, p in itertools.product(samples, (p_lo, p_hi)):
        Mx = np.asarray(_configuration_function(model, p)(x))
        frob = max(frob, float(np.sum((np.eye(n) - np.linalg.inv(Mx)) ** 2)))
    frobenius = Extreme(certified=c0 * c0, sampled=frob, argmax=lam_min.argmax,
                        boxes=lam_min.boxes + lam_max.boxes,
                        converged=lam_min.converged and lam_max.converged)
    return InertiaBounds(lam_max_M=lam_max, lam_min_M=lam_min, frobenius_sq=frobenius,
                         m=m, c0=c0, m_sampled=1.0 / lam_max.sampled,
                         c0_sampled=math.sqrt(frob))
