"""Branch and bound that proves upper bounds on maxima over S (Theorems 1 and 2).

Theorem 1 needs ε_N ≥ max_S ‖f − Wᵀφ‖; Theorem 2 needs ‖f‖ ≤ η(‖x‖) on S, that is
max_S (‖f‖ − η(‖x‖)) ≤ 0. Both maxima are bounded here: the box of S (time or phases,
e, ė, the varying arm parameters) is split best first; on every box the objective is
enclosed with affine arithmetic (:func:`flnn_sym.proof.model.evaluate_boxes`) at each corner
of the disturbance range (f is affine in d and both objectives are convex in f, so their
maxima over the disturbance box sit at its corners: the corners cover the whole range
exactly), and the largest enclosure still queued is the proved upper bound.

- Objective of Theorem 1: ‖r‖² with r = f − Wᵀφ as an affine form (its upper end, then √
  rounded up).
- Objective of Theorem 2: √(‖f‖²) − (δ₁ + δ₂√(‖x‖²) + δ₃‖x‖²), every part affine (η is
  non-decreasing in ‖x‖ for δ ≥ 0, but the affine form keeps the correlation of ‖f‖ and
  ‖x‖ instead of pairing the largest ‖f‖ with the smallest ‖x‖).
- Bisection: the coordinate k maximising |aₖ| + e·wₖ/Σw, where aₖ is the objective's
  affine coefficient (its sensitivity to coordinate k over the box), e its nonlinear
  error radius and wₖ the box's width relative to the root box.
- Lower bound: the objective at every child's centre in floating point, and local
  maximisation (L-BFGS-B from SciPy) every 25 rounds from the best point and from the
  centre of the child with the largest enclosure. The gap
  (upper − lower)/|lower| says how tight the proved bound is.
- Boxes whose enclosure is below the best value found are dropped; the largest dropped
  enclosure is kept, so the result is max(largest queued, largest dropped) and never rests
  on a floating-point lower bound.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from .model import ProofSet, evaluate_boxes, evaluate_points

__all__ = [
    "Objective",
    "ProvedBound",
    "residual_objective",
    "eta_objective",
    "prove_max",
    "proved_eta",
    "METHOD",
]

METHOD = ("branch and bound over the box of S with outward-rounded affine arithmetic "
          "(flnn_sym.proof.intervals), the disturbance range by its corners (f is affine in d)")
"""How a :class:`ProvedBound` was obtained."""


@dataclass(frozen=True)
class Objective:
    """What is maximised over S.

    Parameters
    ----------
    kind : str
        ``residual`` (‖f − Wᵀφ‖, Theorem 1) or ``eta_excess`` (‖f‖ − η(‖x‖), Theorem 2).
    W : (N, 2) ndarray or None
        The ideal weights (``residual``).
    delta : (3,) ndarray or None
        δ₁, δ₂, δ₃ ≥ 0 of η (``eta_excess``).

    Notes
    -----
    Built by :func:`residual_objective` or :func:`eta_objective`.
    """

    kind: str
    W: np.ndarray | None = None
    delta: np.ndarray | None = None

    def as_dict(self) -> dict:
        """Return the objective as a JSON-ready dict.

        Returns
        -------
        dict
            Kind and its constants.

        Notes
        -----
        The upper bound is sound whatever the budget; see the module docstring.
        """
        return {"kind": self.kind,
                "W": None if self.W is None else self.W.tolist(),
                "delta": None if self.delta is None else self.delta.tolist()}


def residual_objective(W) -> Objective:
    """Theorem 1's ‖f − Wᵀφ‖.

    Parameters
    ----------
    W : (N, 2) array_like
        Ideal weights.

    Returns
    -------
    Objective
        The objective.

    Notes
    -----
    The upper bound is sound whatever the budget; see the module docstring.
    """
    return Objective(kind="residual", W=np.array(W, dtype=float))


def eta_objective(delta) -> Objective:
    """Theorem 2's ‖f‖ − η(‖x‖), η = δ₁ + δ₂‖x‖ + δ₃‖x‖² of (23).

    Parameters
    ----------
    delta : (3,) array_like
        δ₁, δ₂, δ₃ ≥ 0.

    Returns
    -------
    Objective
        The objective.

    Raises
    ------
    ValueError
        When a δ is negative (η must be non-decreasing in ‖x‖).

    Notes
    -----
    The upper bound is sound whatever the budget; see the module docstring.
    """
    delta = np.array(delta, dtype=float)
    if delta.shape != (3,) or np.any(delta < 0):
        raise ValueError("eta needs three non-negative coefficients")
    return Objective(kind="eta_excess", delta=delta)


@dataclass(frozen=True)
class ProvedBound:
    """A proved upper bound on max over S of an objective, and how tight it is.

    Parameters
    ----------
    objective : str
        ``residual`` or ``eta_excess``.
    upper : float
        Proved upper bound (outward-rounded enclosures over the whole set).
    lower : float
        Largest value found at a point (attained, up to floating-point evaluation).
    argmax : dict
        That point: every coordinate by name and the disturbance corner ``d``.
    gap : float
        (upper − lower)/max(|lower|, scale).
    boxes : int
        Boxes enclosed.
    seconds : float
        Wall time.
    converged : bool
        True when the target gap was met before the budget ran out.
    rtol : float
        The target gap.
    domain : dict
        The set S (:meth:`flnn_sym.proof.model.ProofSet.as_dict`), with the statement of the
        time domain.
    method : str
        :data:`METHOD`.
    workers : int
        Processes used.
    label : str
        ``proved``: ``upper`` holds on all of S by outward-rounded arithmetic.
    constants : dict
        The objective's constants (W or δ), so that the result can be re-checked.

    Notes
    -----
    ``upper`` is sound whether or not the run converged; the gap only says how much it
    could still drop.
    """

    objective: str
    upper: float
    lower: float
    argmax: dict
    gap: float
    boxes: int
    seconds: float
    converged: bool
    rtol: float
    domain: dict = field(repr=False)
    method: str = METHOD
    workers: int = 1
    label: str = "proved"
    constants: dict = field(default_factory=dict, repr=False)

    def as_dict(self) -> dict:
        """Return the result as a JSON-ready dict.

        Returns
        -------
        dict
            Every field.

        Notes
        -----
        The upper bound is sound whatever the budget; see the module docstring.
        """
        return {"objective": self.objective, "label": self.label, "upper": self.upper,
                "lower": self.lower, "argmax": self.argmax, "gap": self.gap,
                "boxes": self.boxes, "seconds": self.seconds, "converged": self.converged,
                "rtol": self.rtol, "domain": self.domain, "method": self.method,
                "workers": self.workers, "constants": self.constants}


# --------------------------------------------------------------------------- box bounds
def _sqrt_up(x: np.ndarray) -> np.ndarray:
    return np.nextafter(np.sqrt(np.maximum(x, 0.0)), np.inf)


def _box_bounds(ps: ProofSet, obj: Objective, lo: np.ndarray, hi: np.ndarray,
                root_width: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Upper bounds of the objective on boxes, and the coordinate to split each along."""
    bm = evaluate_boxes(ps, lo, hi, obj.W if obj.kind == "residual" else None)
    uppers, forms = [], []
    for f1, f2 in bm.f:
        if obj.kind == "residual":
            q = (f1 - bm.fit[0]).square() + (f2 - bm.fit[1]).square()
            uppers.append(_sqrt_up(q.upper()))
        else:
            d1, d2, d3 = (float(v) for v in obj.delta)
            nf = (f1.square() + f2.square()).sqrt()
            nx = bm.x_sq.sqrt()
            eta = d1 + (nx.scale(d2) + bm.x_sq.scale(d3))
            q = nf - eta
            uppers.append(q.upper())
        forms.append(q)
    U = np.stack(uppers)                     # (C, B)
    worst = np.argmax(U, axis=0)
    B = lo.shape[0]
    a = np.stack([q.a for q in forms])[worst, np.arange(B)]        # (B, n)
    w = np.stack([q.weights() for q in forms])[worst, np.arange(B)]
    e = np.stack([q.e for q in forms])[worst, np.arange(B)]
    width = (hi - lo) / root_width
    share = width / np.maximum(np.sum(width, axis=1, keepdims=True), 1e-300)
    # affine sensitivity plus the nonlinear error attributed to each coordinate; a box whose
    # error is not finite is cut along its relatively widest coordinate
    score = np.abs(a) + np.where(np.isfinite(w), w, 0.0) + np.where(
        np.isfinite(e), 0.0, 1.0)[:, None] * share
    score = np.where(hi > lo, score, -1.0)
    return np.max(U, axis=0), np.argmax(score, axis=1)


def _point_values(ps: ProofSet, obj: Objective, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The objective at points (max over the disturbance corners) and the maximising corner."""
    f, phi = evaluate_points(ps, X)
    if obj.kind == "residual":
        fit = obj.W.T @ phi
        vals = np.sqrt(np.sum((f - fit[None]) ** 2, axis=1))
    else:
        k = len(ps.time.names)
        nx = np.linalg.norm(X[:, k:k + 4], axis=1)
        eta = obj.delta[0] + obj.delta[1] * nx + obj.delta[2] * nx**2
        vals = np.linalg.norm(f, axis=1) - eta[None]
    corner = np.argmax(vals, axis=0)
    return vals[corner, np.arange(X.shape[0])], corner


def _local_max(ps: ProofSet, obj: Objective, x0: np.ndarray, lo: np.ndarray,
               hi: np.ndarray, iterations: int = 60) -> tuple[float, np.ndarray]:
    """Local maximisation from x0 (L-BFGS-B, central differences in one batched call)."""
    n = x0.size
    scale = np.where(hi > lo, hi - lo, 1.0)

    def fun(y):
        x = lo + y * scale
        h = 1e-7
        pts = np.vstack([x, x + h * scale * np.eye(n), x - h * scale * np.eye(n)])
        pts = np.clip(pts, lo, hi)
        v, _ = _point_values(ps, obj, pts)
        step = (pts[1:n + 1] - pts[n + 1:]) / scale
        den = np.diag(step)
        grad = np.where(den > 0, (v[1:n + 1] - v[n + 1:]) / np.where(den > 0, den, 1.0), 0.0)
        return -v[0], -grad

    y0 = (x0 - lo) / scale
    res = minimize(fun, y0, jac=True, method="L-BFGS-B", bounds=[(0.0, 1.0)] * n,
                   options={"maxiter": iterations})
    x = np.clip(lo + res.x * scale, lo, hi)
    v, _ = _point_values(ps, obj, x[None])
    return float(v[0]), x


@dataclass
class _State:
    best: float
    best_x: np.ndarray
    boxes: int = 0
    dropped: float = -math.inf


def _first_best(ps: ProofSet, obj: Objective, lo0: np.ndarray, hi0: np.ndarray, *,
                seed: int, hints: np.ndarray | None) -> _State:
    """The best point of random starts, hints and a few local maximisations in a box."""
    rng = np.random.default_rng(seed)
    starts = lo0 + (hi0 - lo0) * rng.random((2048, ps.n))
    if hints is not None and len(hints):
        hints = np.clip(np.atleast_2d(hints), lo0, hi0)
        starts = np.vstack([starts, hints])
    v, _ = _point_values(ps, obj, starts)
    order = np.argsort(v)[::-1]
    state = _State(best=float(v[order[0]]), best_x=starts[order[0]].copy())
    for i in order[:4]:
        val, x = _local_max(ps, obj, starts[i], lo0, hi0)
        if val > state.best:
            state.best, state.best_x = val, x
    return state


def _search(ps: ProofSet, obj: Objective, lo0: np.ndarray, hi0: np.ndarray, *, rtol: float,
            max_boxes: int, batch: int, seed: int, hints: np.ndarray | None,
            time_limit: float, scale: float, floor: float = -math.inf,
            target: float | None = None) -> tuple[float, _State, bool]:
    """Best-first branch and bound on one box; returns (upper, state, converged).

    ``floor`` is a value attained elsewhere in S (another worker's slab): boxes below it
    cannot hold the maximum over S and the gap is measured against it. With ``target`` the
    search stops as soon as the upper bound is at most the target (proved) or a point
    exceeds it (refuted).
    """
    n = ps.n
    root_width = np.where(ps.upper > ps.lower, ps.upper - ps.lower, 1.0)
    state = _first_best(ps, obj, lo0, hi0, seed=seed, hints=hints)
    U, split = _box_bounds(ps, obj, lo0[None], hi0[None], root_width)
    pool = _Pool(n)
    pool.push(lo0[None], hi0[None], U, split)
    state.boxes = 1
    t_start = time.perf_counter()
    rounds = 0
    while True:
        best = max(state.best, floor)
        state.dropped = max(state.dropped, pool.prune(best))
        upper = max(pool.top(), state.dropped)
        if target is not None and (upper <= target or state.best > target):
            return upper, state, True
        if target is None and upper - best <= rtol * max(abs(best), scale):
            return upper, state, True
        if state.boxes >= max_boxes or time.perf_counter() - t_start > time_limit:
            return upper, state, False
        lo, hi, k = pool.take(batch)
        m = lo.shape[0]
        rows = np.arange(m)
        mid = 0.5 * (lo[rows, k] + hi[rows, k])
        left_hi, right_lo = hi.copy(), lo.copy()
        left_hi[rows, k] = mid
        right_lo[rows, k] = mid
        c_lo = np.vstack([lo, right_lo])
        c_hi = np.vstack([left_hi, hi])
        U, split = _box_bounds(ps, obj, c_lo, c_hi, root_width)
        state.boxes += 2 * m
        centres = 0.5 * (c_lo + c_hi)
        v, _ = _point_values(ps, obj, centres)
        i = int(np.argmax(v))
        if v[i] > state.best:
            state.best, state.best_x = float(v[i]), centres[i].copy()
        rounds += 1
        if rounds % 25 == 0:
            # from the best point, and from the centre of the child with the largest bound
            # (where an unseen maximum most likely sits)
            for x0 in (state.best_x, centres[int(np.argmax(U))]):
                val, x = _local_max(ps, obj, x0, lo0, hi0)
                if val > state.best:
                    state.best, state.best_x = val, x
        pool.push(c_lo, c_hi, U, split)


class _Pool:
    """The queued boxes: preallocated arrays, dead slots marked by U = −inf, compacted
    when half are dead (so a round costs O(batch + pool/rounds), not a copy of the pool)."""

    def __init__(self, n: int, capacity: int = 1 << 14) -> None:
        self.lo = np.empty((capacity, n))
        self.hi = np.empty((capacity, n))
        self.U = np.full(capacity, -math.inf)
        self.k = np.zeros(capacity, dtype=np.int64)
        self.size = 0
        self.dead = 0

    def push(self, lo, hi, U, k) -> None:
        m = lo.shape[0]
        if self.size + m > self.U.size:
            self._compact(self.size + m)
        sl = slice(self.size, self.size + m)
        self.lo[sl], self.hi[sl], self.U[sl], self.k[sl] = lo, hi, U, k
        self.size += m

    def _compact(self, need: int) -> None:
        alive = np.flatnonzero(self.U[:self.size] > -math.inf)
        capacity = max(self.U.size, 2 * (alive.size + need - self.size))
        lo, hi = np.empty((capacity, self.lo.shape[1])), np.empty((capacity, self.lo.shape[1]))
        U, k = np.full(capacity, -math.inf), np.zeros(capacity, dtype=np.int64)
        a = alive.size
        lo[:a], hi[:a], U[:a], k[:a] = (self.lo[alive], self.hi[alive], self.U[alive],
                                        self.k[alive])
        self.lo, self.hi, self.U, self.k, self.size, self.dead = lo, hi, U, k, a, 0

    def prune(self, best: float) -> float:
        """Drop the boxes whose bound is ≤ best; return the largest dropped bound."""
        U = self.U[:self.size]
        drop = (U <= best) & (U > -math.inf)
        if not drop.any():
            return -math.inf
        worst = float(np.max(U[drop]))
        U[drop] = -math.inf
        self.dead += int(drop.sum())
        return worst

    def top(self) -> float:
        return float(np.max(self.U[:self.size])) if self.size else -math.inf

    def take(self, m: int):
        """Remove and return the m boxes with the largest bounds (lo, hi, split coordinate)."""
        alive = self.size - self.dead
        m = min(m, alive)
        U = self.U[:self.size]
        sel = np.argpartition(U, self.size - m)[self.size - m:]
        out = self.lo[sel].copy(), self.hi[sel].copy(), self.k[sel].copy()
        U[sel] = -math.inf
        self.dead += m
        if self.dead > self.size // 2 and self.size > 4096:
            self._compact(0)
        return out


def _worker(args):
    ps, obj, lo, hi, kwargs = args
    upper, state, converged = _search(ps, obj, lo, hi, **kwargs)
    return upper, state.best, state.best_x, state.boxes, converged


def prove_max(ps: ProofSet, objective: Objective, *, rtol: float = 0.01,
              max_boxes: int = 200_000, batch: int = 512, seed: int = 0, hints=None,
              time_limit: float = math.inf, workers: int = 1,
              target: float | None = None) -> ProvedBound:
    """Prove an upper bound on max over S of ``objective`` by branch and bound.

    Parameters
    ----------
    ps : ProofSet
        The set S and the model constants (:func:`flnn_sym.proof.model.proof_set`).
    objective : Objective
        :func:`residual_objective` or :func:`eta_objective`.
    rtol : float
        Target gap (upper − lower)/max(|lower|, scale) with scale = 1 (residual) or
        δ₁ (eta excess, whose maximum is near 0).
    max_boxes : int
        Budget of box enclosures (per worker).
    batch : int
        Boxes split per round (vectorised).
    seed : int
        Seed of the random starting points of the lower bound.
    hints : (H, n) array_like or None
        Extra starting points (e.g. a known worst point).
    time_limit : float
        Seconds (per worker) after which the search stops (still sound).
    workers : int
        Processes; the root box is cut into that many slabs along its widest coordinate,
        after a first search of the whole box whose best value every slab prunes against.
    target : float or None
        Stop as soon as the upper bound is at most ``target`` (a claim proved) or a point
        exceeds it (refuted), instead of at the gap ``rtol``.

    Returns
    -------
    ProvedBound
        The proved upper bound, the best point, the gap and the cost.

    Notes
    -----
    The upper bound is sound whatever the budget; see the module docstring.
    """
    t0 = time.perf_counter()
    scale = 1.0 if objective.kind == "residual" else max(float(objective.delta[0]), 1.0)
    hints = None if hints is None else np.atleast_2d(np.asarray(hints, dtype=float))
    kwargs = dict(rtol=rtol, max_boxes=max_boxes, batch=batch, seed=seed, hints=hints,
                  time_limit=time_limit, scale=scale, target=target)
    first = None
    if workers > 1:
        first = _first_best(ps, objective, ps.lower, ps.upper, seed=seed, hints=hints)
        extra = first.best_x[None]
        kwargs.update(floor=first.best,
                      hints=extra if hints is None else np.vstack([hints, extra]))
    if workers <= 1:
        upper, state, converged = _search(ps, objective, ps.lower, ps.upper, **kwargs)
        parts = [(upper, state.best, state.best_x, state.boxes, converged)]
    else:
        k = int(np.argmax((ps.upper - ps.lower) / np.where(ps.upper > ps.lower,
                                                            ps.upper - ps.lower, 1.0)))
        cuts = np.linspace(ps.lower[k], ps.upper[k], workers + 1)
        cuts[0], cuts[-1] = ps.lower[k], ps.upper[k]
        jobs = []
        for j in range(workers):
            lo, hi = ps.lower.copy(), ps.upper.copy()
            lo[k], hi[k] = cuts[j], cuts[j + 1]
            jobs.append((ps, objective, lo, hi, {**kwargs, "seed": seed + j}))
        with ProcessPoolExecutor(max_workers=workers) as pool:
            parts = list(pool.map(_worker, jobs))
    if first is not None:
        parts.append((first.best, first.best, first.best_x, 0, True))
    upper = max(p[0] for p in parts)
    j = int(np.argmax([p[1] for p in parts]))
    best, best_x = parts[j][1], parts[j][2]
    _, corner = _point_values(ps, objective, best_x[None])
    argmax = {name: float(v) for name, v in zip(ps.names, best_x, strict=True)}
    argmax["d"] = ps.d_corners[int(corner[0])].tolist()
    gap = (upper - best) / max(abs(best), scale)
    return ProvedBound(objective=objective.kind, upper=float(upper), lower=float(best),
                       argmax=argmax, gap=float(gap), boxes=int(sum(p[3] for p in parts)),
                       seconds=time.perf_counter() - t0,
                       converged=bool(all(p[4] for p in parts) if target is not None
                                      else gap <= rtol or all(p[4] for p in parts)),
                       rtol=rtol,
                       domain=ps.as_dict(), workers=max(1, workers),
                       constants=objective.as_dict())


def proved_eta(delta, bound: ProvedBound) -> tuple[float, float, float]:
    """η of (23) raised so that ‖f‖ ≤ η holds on all of S.

    Parameters
    ----------
    delta : (3,) array_like
        The fitted δ₁, δ₂, δ₃.
    bound : ProvedBound
        :func:`prove_max` of :func:`eta_objective` (delta) over S.

    Returns
    -------
    tuple of float
        (δ₁ + max(U, 0) rounded up, δ₂, δ₃): ‖f‖ ≤ δ₁' + δ₂‖x‖ + δ₃‖x‖² on S.

    Raises
    ------
    ValueError
        When ``bound`` is not a bound of ‖f‖ − η for these δ.

    Notes
    -----
    ‖f‖ − η ≤ U on S gives ‖f‖ ≤ (δ₁ + U) + δ₂‖x‖ + δ₃‖x‖²; the sum is rounded up.
    """
    delta = [float(v) for v in delta]
    if bound.objective != "eta_excess" or bound.constants.get("delta") != delta:
        raise ValueError("the bound is not the eta excess of these coefficients")
    raised = math.nextafter(delta[0] + max(bound.upper, 0.0), math.inf)
    return raised, delta[1], delta[2]

