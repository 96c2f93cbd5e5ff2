"""Whether any certificate of Theorem 1's form can close: a proved lower bound for every W.

Theorem 1 bounds limsup ‖x‖ for ideal weights W and ε_N ≥ ‖f − Wᵀφ‖ on a compact set S.
The bound is self-consistent only when the region it promises, the projection on x of
{V ≤ max(V(0), δ/λ)}, lies inside S's x-box ("closure"). This module proves, for one
controller (Q, P, F, κ, ν, c₀ fixed) and one box, that **no** choice of W, ε_N and Young
weight γ closes, or says that it cannot prove it:

1. :func:`residual_lower_bound`: for the points of a sample set (every point lies in S), the
   linear program ``min_W max_{k,j} u_jᵀ(f_k − Wᵀφ_k)`` over J unit directions u_j is a lower
   bound of ``min_W max_k ‖f_k − Wᵀφ_k‖`` (u_jᵀv ≤ ‖v‖). Its dual solution μ ≥ 0, Σμ = 1 is a
   certificate: for **every** W, max over S of ‖f − Wᵀφ‖ ≥ Σ μ_kj u_jᵀf_k − ⟨W, R⟩ ≥
   b − r‖W‖_F with R = Σ μ_kj φ_k u_jᵀ (zero up to the LP's round-off) and r ≥ ‖R‖_F.
   b and r are re-evaluated at the dual's support points by outward-rounded interval
   arithmetic on the model's own expression graph (:mod:`flnn_sym.proof.tape`), so they are
   proved, not sampled: any W has a point of S where the residual is at least b − r‖W‖_F.
2. :func:`closure_lower_bound`: δ = ½κ‖W‖² + ½(‖PB‖²/γ)ε_N² + νc₀ ≥
   ½κρb²/(κ + ρr²) + νc₀ (ρ = ‖PB‖²/γ, minimised over ‖W‖ in closed form), and
   λ = min{(λ_min(Q) − γ)/λ_max(P), κ/λ_max(F⁻¹)}; a partition of γ ∈ (0, λ_min(Q)) gives a
   proved lower bound L of δ/λ over every W and γ. The region then reaches at least
   √(2L(P⁻¹)_ii) along axis i; where that exceeds the box on some axis, no certificate of
   the theorem's form closes on that box. The spectral norm ‖PB‖₂ (≤ ‖PB‖_F) is used, so the
   conclusion holds for the sharper form of the ε-step too.

Every constant enters in the direction that weakens the conclusion (λ_min(Q) and the Rayleigh
bounds rounded so that L can only be smaller); the comparisons are exact rationals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import mpmath
import numpy as np

from ..design.controller import ControllerDesign
from ..proof import exact
from ..proof.tape import interval_function
from ..scenario import Scenario
from .samples import SampleSet, model_error_function

__all__ = [
    "ResidualLowerBound",
    "ClosureLowerBound",
    "model_evaluator",
    "residual_lower_bound",
    "closure_lower_bound",
]

_iv = mpmath.iv

DIRECTIONS = 32
"""Unit directions of the polyhedral norm in the LP (it under-estimates ‖v‖ by at most
1 − cos(π/J) = 0.5 %, which only weakens the bound)."""

GAMMA_CELLS = 4000
"""Cells of the partition of γ ∈ (0, λ_min(Q)) over which δ/λ is bounded below."""

_SUPPORT_TOL = 1e-12
"""Dual weights below this (relative to the largest) are dropped before the exact check
(dropping mass only moves R and b by what the interval re-evaluation then accounts for)."""


@dataclass(frozen=True)
class ResidualLowerBound:
    """A proved statement: every W has a point of S with ‖f − Wᵀφ‖ ≥ b − r‖W‖_F.

    Parameters
    ----------
    b : float
        Rounded down.
    r : float
        ≥ ‖R‖_F, rounded up (R = Σ μ φ uᵀ; zero up to the LP's round-off).
    lp_value : float
        The LP's optimal value on the samples (a float, for comparison with b).
    support : tuple of dict
        The points (t, x, arm, d) the dual puts weight on, each with its weight.
    samples : int
        Points × disturbance corners the LP saw.
    directions : int
        Unit directions of the polyhedral norm.

    Notes
    -----
    b and r come from an outward-rounded re-evaluation of f and φ at the support points, so
    the statement holds for the exact model, not only for its floating-point samples.
    """

    b: float
    r: float
    lp_value: float
    support: tuple[dict, ...]
    samples: int
    directions: int

    def as_dict(self) -> dict:
        """Return the bound as JSON data.

        Returns
        -------
        dict
            Every field.

        Notes
        -----
        The support points make the bound re-checkable from the file.
        """
        return {"b": self.b, "r": self.r, "lp_value": self.lp_value,
                "support": list(self.support), "samples": self.samples,
                "directions": self.directions,
                "statement": "for every W: max over S of ||f - W^T phi|| >= b - r ||W||_F "
                             "(proved: LP dual re-evaluated in interval arithmetic)"}


@dataclass(frozen=True)
class ClosureLowerBound:
    """A proved lower bound of the region any certificate of Theorem 1's form promises.

    Parameters
    ----------
    level : float
        L ≤ δ/λ for every W, ε_N consistent with the residual bound, and γ; rounded down.
    extent : tuple of float
        √(2L(P⁻¹)_ii): the region reaches at least this along each axis of x.
    x_box : tuple of float
        The box of S.
    closes_impossible : bool
        True when the extent exceeds the box on some axis, decided exactly: then no
        certificate of the theorem's form closes on this box.
    worst_axis : int
        The axis with the largest extent/box.
    ratio : float
        Extent/box on that axis.

    Notes
    -----
    A False ``closes_impossible`` proves nothing: the lower bound may just be too weak.
    """

    level: float
    extent: tuple[float, ...]
    x_box: tuple[float, ...]
    closes_impossible: bool
    worst_axis: int
    ratio: float

    def as_dict(self) -> dict:
        """Return the bound as JSON data.

        Returns
        -------
        dict
            Every field.

        Notes
        -----
        ``closes_impossible`` is the exact verdict; the floats are for reading.
        """
        return {"level": self.level, "extent": list(self.extent), "x_box": list(self.x_box),
                "closes_impossible": self.closes_impossible, "worst_axis": self.worst_axis,
                "ratio": self.ratio}


def _directions(count: int) -> np.ndarray:
    """(J, 2) unit vectors shrunk by 2⁻⁴⁰, so ‖u_j‖ ≤ 1 holds exactly (checked)."""
    angles = 2 * np.pi * np.arange(count) / count
    u = np.stack([np.cos(angles), np.sin(angles)], axis=1) * (1 - 2.0**-40)
    for a, b in u:
        if Fraction(float(a)) ** 2 + Fraction(float(b)) ** 2 > 1:  # pragma: no cover
            raise ArithmeticError("a direction is longer than 1")
    return u


LP_METHODS = ("highs", "highs-ipm", "highs-ds")
"""HiGHS solvers tried in turn: the default one can stop with numerical difficulties on a
badly scaled working set (residuals of 10⁴ against φ near 0 on the largest boxes), where the
interior point method still solves it. Any solver's duals make a valid certificate."""


def _lp(phi: np.ndarray, f: np.ndarray, u: np.ndarray):
    """min t s.t. u_jᵀ(f_k − Wᵀφ_k) ≤ t on the given points: (value, W (N, 2), duals (J, K)),
    or None when no solver of :data:`LP_METHODS` solves it."""
    from scipy.optimize import linprog

    N, K = phi.shape
    J = u.shape[0]
    A_W = np.concatenate([np.hstack([-u[j, 0] * phi.T, -u[j, 1] * phi.T]) for j in range(J)])
    rhs = np.concatenate([-(u[j] @ f) for j in range(J)])
    A_ub = np.hstack([A_W, -np.ones((K * J, 1))])
    cost = np.zeros(2 * N + 1)
    cost[-1] = 1.0
    for method in LP_METHODS:
        result = linprog(cost, A_ub=A_ub, b_ub=rhs, bounds=[(None, None)] * (2 * N + 1),
                         method=method)
        if result.status == 0:
            break
    else:
        return None
    W = np.stack([result.x[:N], result.x[N:2 * N]], axis=1)
    return float(result.fun), W, (-np.asarray(result.ineqlin.marginals)).reshape(J, K)


def _solve_lp(phi: np.ndarray, f: np.ndarray, u: np.ndarray, *, start: int = 512,
              add: int = 256, rounds: int = 40):
    """The LP over all points by constraint generation: (value, duals (J, K) on all points).

    Starts from the ``start`` points of largest ‖f‖ and adds the ``add`` worst violators of
    the current W until none is left (then the working-set LP is the full LP). Its duals are
    a valid certificate at every round, so stopping early only weakens the bound: a round
    that no solver solves ends the generation with the last round's duals.
    """
    K = phi.shape[1]
    working = np.argsort(-np.hypot(f[0], f[1]))[:min(start, K)]
    solved = None
    for _ in range(rounds):
        attempt = _lp(phi[:, working], f[:, working], u)
        if attempt is None:
            if solved is None:
                raise ArithmeticError("the residual LP failed with every HiGHS solver")
            working = solved
            break
        (value, W, mu), solved = attempt, working
        residual = u @ (f - W.T @ phi)                     # (J, K)
        worst = residual.max(axis=0)
        worst[working] = -np.inf
        violators = np.flatnonzero(worst > value * (1 + 1e-9) + 1e-12)
        if violators.size == 0:
            break
        order = violators[np.argsort(-worst[violators])][:add]
        working = np.concatenate([working, order])
    full = np.zeros((u.shape[0], K))
    full[:, working] = mu
    return value, full


def model_evaluator(samples: SampleSet, *, scenario: Scenario, design: ControllerDesign):
    """Interval f and φ at a sample: the exact model's enclosure, for :func:`residual_lower_bound`.

    Parameters
    ----------
    samples : SampleSet
        The points.
    scenario : Scenario
        Supplies the model.
    design : ControllerDesign
        The nominal arm and gains.

    Returns
    -------
    callable
        ``evaluate(corner, index) -> (f, phi)``, lists of ``mpmath.iv.mpf`` enclosing the
        exact f of (5) and φ of (6) at that point and disturbance corner.

    Notes
    -----
    The enclosures come from :func:`flnn_sym.proof.tape.interval_function` on the same CasADi
    function the samples were computed with.
    """
    fn = interval_function(model_error_function(scenario.flnn, scenario.trajectory))
    k = [float(v) for v in np.asarray(design.constants()).ravel()]

    def evaluate(corner: int, index: int):
        return fn([samples.t[index]], samples.x[:, index], samples.p[:, index],
                  samples.d_corners[corner], k)
    return evaluate


def residual_lower_bound(samples: SampleSet, *, evaluate,
                         directions: int = DIRECTIONS) -> ResidualLowerBound:
    """Prove a lower bound of max over S of ‖f − Wᵀφ‖ that holds for every W.

    Parameters
    ----------
    samples : SampleSet
        Points of S with f and φ evaluated (every disturbance corner).
    evaluate : callable
        ``evaluate(corner, index) -> (f, phi)`` as intervals that enclose the exact values
        (:func:`model_evaluator`); the support points are re-evaluated with it.
    directions : int
        Unit directions J of the polyhedral norm.

    Returns
    -------
    ResidualLowerBound
        b, r and the support points.

    Notes
    -----
    The LP is solved in floating point by HiGHS; only its dual weights are used, and the
    statement is re-derived from them in interval arithmetic, so a poor LP solution gives a
    weaker bound, never a wrong one.
    """
    u = _directions(directions)
    C, _, K = samples.f.shape
    phi = np.tile(samples.phi, (1, C))
    f = np.concatenate([samples.f[c] for c in range(C)], axis=1)
    value, mu = _solve_lp(phi, f, u)
    mu = mu.ravel()
    mu = np.where(mu > _SUPPORT_TOL * mu.max(), mu, 0.0)
    picked = np.flatnonzero(mu)
    weights = [Fraction(float(mu[i])) for i in picked]
    total = sum(weights, Fraction(0))
    weights = [w / total for w in weights]
    b = _iv.mpf(0)
    R = [[_iv.mpf(0), _iv.mpf(0)] for _ in range(samples.phi.shape[0])]
    support = []
    Kc = phi.shape[1]
    for row, w in zip(picked, weights, strict=True):
        j, col = divmod(int(row), Kc)
        corner, index = divmod(col, K)
        f_iv, phi_iv = evaluate(corner, index)
        w_iv = _iv.mpf(w.numerator) / w.denominator
        uj = [_iv.mpf(float(u[j, 0])), _iv.mpf(float(u[j, 1]))]
        b += w_iv * (uj[0] * f_iv[0] + uj[1] * f_iv[1])
        for n, ph in enumerate(phi_iv):
            R[n][0] += w_iv * ph * uj[0]
            R[n][1] += w_iv * ph * uj[1]
        support.append({**samples.describe(corner, index, float(np.hypot(*f[:, col]))),
                        "weight": float(w), "direction": j})
    r_sq = _iv.mpf(0)
    for row_R in R:
        for entry in row_R:
            r_sq += entry ** 2
    r = float(_iv.sqrt(r_sq).b)
    return ResidualLowerBound(b=float(b.a), r=r, lp_value=value, support=tuple(support),
                              samples=int(phi.shape[1]), directions=directions)


def _rayleigh(matrix: np.ndarray, which: int) -> Fraction:
    """vᵀMv/vᵀv for LAPACK's eigenvector ``which`` (exact): ≥ λ_min and ≤ λ_max of M."""
    _, vectors = np.linalg.eigh(matrix)
    v = vectors[:, which]
    return exact.quadratic_form(v, matrix) / exact.quadratic_form(v, np.eye(v.size))


def _spectral_lower(matrix: np.ndarray) -> Fraction:
    """A rational s² ≤ ‖M‖₂²: ‖Mv‖²/‖v‖² at the top right singular vector, exactly."""
    v = np.linalg.svd(matrix)[2][0]
    M = exact.rational_matrix(matrix)
    vq = exact.rational_matrix(np.asarray(v, dtype=float).reshape(-1, 1))
    Mv = M * vq
    num = (Mv.transpose() * Mv).to_list()[0][0]
    den = (vq.transpose() * vq).to_list()[0][0]
    return exact.as_fraction(num) / exact.as_fraction(den)


def _least_ratio(edges: list, *, lamQ, lamP, kap_over_lamF, kap, cnu, pb, bb2, rr2):
    """min over the cells [γ_a, γ_b] of the lower end of δ(γ_b)/λ̄(γ_a), or None.

    On each cell, with ρ = ‖PB‖²/γ_b: δ = κρb²/(2(κ + ρr²)) + νc₀ and λ̄ = min{(λ_min(Q) −
    γ_a)/λ_max(P), κ/λ_max(F⁻¹)} (upper end); cells with λ̄ <= 0 are skipped. The operations
    are those of ``mpmath.iv`` at its precision (outward rounding, the same results), called
    on the endpoint pairs directly: the context's conversions and wrappers would cost ten
    times the arithmetic over thousands of cells.
    """
    from mpmath import libmp

    prec = _iv.prec
    add, sub, mul, div = libmp.mpi_add, libmp.mpi_sub, libmp.mpi_mul, libmp.mpi_div
    lt, le = libmp.mpi_lt, libmp.mpi_le
    floor, ceiling, from_float = libmp.round_floor, libmp.round_ceiling, libmp.from_float
    two, zero = _iv.mpf(2)._mpi_, _iv.mpf(0)._mpi_
    lam_F_bound = kap_over_lamF._mpi_[1]
    lam_F_bound = (lam_F_bound, lam_F_bound)
    lamQ, lamP, kap, cnu = lamQ._mpi_, lamP._mpi_, kap._mpi_, cnu._mpi_
    pb, bb2, rr2 = pb._mpi_, bb2._mpi_, rr2._mpi_
    best = None
    for g_a, g_b in zip(edges[:-1], edges[1:], strict=True):
        ga = (from_float(g_a, prec, floor), from_float(g_a, prec, ceiling))
        gb = (from_float(g_b, prec, floor), from_float(g_b, prec, ceiling))
        rho = div(pb, gb, prec)
        delta = add(div(mul(mul(kap, rho, prec), bb2, prec),
                        mul(two, add(kap, mul(rho, rr2, prec), prec), prec), prec), cnu, prec)
        upper = div(sub(lamQ, ga, prec), lamP, prec)[1]
        lam_upper = (upper, upper)
        if lt(lam_F_bound, lam_upper):          # min(.., ..) keeps the first unless the
            lam_upper = lam_F_bound             # second is smaller
        if le(lam_upper, zero):
            continue
        low = div(delta, lam_upper, prec)[0]
        ratio = (low, low)
        if best is None or lt(ratio, best):
            best = ratio
    return None if best is None else _iv.make_mpf(best)


def closure_lower_bound(bound: ResidualLowerBound, *, design: ControllerDesign,
                        Q: np.ndarray, x_box, cells: int = GAMMA_CELLS) -> ClosureLowerBound:
    """Prove how far the region of any Theorem-1 certificate reaches, and compare with the box.

    Parameters
    ----------
    bound : ResidualLowerBound
        The residual lower bound on this S.
    design : ControllerDesign
        P, F, κ, ν, c₀ of the controller.
    Q : (4, 4) ndarray
        The Q that P solves AᵀP + PA = −Q for.
    x_box : sequence of 4 float
        The box of S.
    cells : int
        Cells of the partition of γ.

    Returns
    -------
    ClosureLowerBound
        The level L ≤ δ/λ, the extents and the exact verdict on the box.

    Notes
    -----
    On a cell [γ_a, γ_b], δ is at least its value at γ_b (δ decreases in γ) and λ at most
    its value at γ_a (λ decreases in γ), so δ(γ_b)/λ(γ_a) bounds δ/λ on the cell; L is the
    least of these over the cells, in interval arithmetic and rounded down.
    """
    P = np.asarray(design.P, dtype=float)
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    # each constant bounded in the direction that can only make L smaller:
    lam_Q = _rayleigh(np.asarray(Q, dtype=float), 0)                   # ≥ λ_min(Q)
    lam_P = _rayleigh(P, -1)                                           # ≤ λ_max(P)
    lam_F_inv = 1 / _rayleigh(np.asarray(design.F, dtype=float), 0)    # ≤ λ_max(F⁻¹)
    PB_sq = _spectral_lower(P @ B)
    kappa, nu, c0 = (Fraction(float(v)) for v in (design.kappa, design.nu, design.c0))
    b = max(Fraction(bound.b), Fraction(0))
    r = Fraction(bound.r)
    iv = _iv.mpf

    def frac(value: Fraction):
        return iv(value.numerator) / value.denominator

    lamQ, lamP, lamF = frac(lam_Q), frac(lam_P), frac(lam_F_inv)
    kap, cnu = frac(kappa), frac(nu * c0)
    pb, bb, rr = frac(PB_sq), frac(b), frac(r)
    # geometric cells near both ends of (0, λ_min(Q))
    edges = [float(lam_Q) * (0.5 * (1 + math.tanh(z)))
             for z in np.linspace(-12.0, 12.0, cells + 1)]
    edges[0], edges[-1] = 0.0, math.nextafter(float(lam_Q), math.inf)   # cover all of (0, λ)
    best = _least_ratio(edges, lamQ=lamQ, lamP=lamP, kap_over_lamF=kap / lamF, kap=kap,
                        cnu=cnu, pb=pb, bb2=bb**2, rr2=rr**2)
    level = Fraction(float(best)) if best is not None else Fraction(0)
    level = Fraction(math.nextafter(float(level), 0.0)) if level > 0 else Fraction(0)
    P_inv = exact.solve(P, np.eye(4)).to_list()
    squared = [2 * level * exact.as_fraction(P_inv[i][i]) for i in range(4)]
    box = [float(v) for v in x_box]
    outside = [sq > Fraction(b_i) ** 2 for sq, b_i in zip(squared, box, strict=True)]
    extent = tuple(math.sqrt(float(sq)) for sq in squared)
    ratios = [e / b_i for e, b_i in zip(extent, box, strict=True)]
    worst = int(np.argmax(ratios))
    return ClosureLowerBound(level=float(level), extent=extent, x_box=tuple(box),
                             closes_impossible=any(outside), worst_axis=worst,
                             ratio=ratios[worst])
