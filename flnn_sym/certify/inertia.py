"""Rigorous bounds on the inertia matrix over the uncertainty box: m and c₀ of eq. (11).

The robustifying term (10) needs m = λ_min(M⁻¹) (a lower bound over every q and every arm
the designer allows) and c₀ ≥ ‖I − M⁻¹‖_F. For the two-link arm M depends on q only
through cos q₂, so q₂ ∈ [−π, π] is exactly c = cos q₂ ∈ [−1, 1]. Each extreme is certified by
branch and bound with outward-rounded interval arithmetic (:mod:`mpmath`'s ``iv``): the box
(c and every parameter whose interval is not a point) is split until the interval upper
bound is within a relative tolerance of the best sampled value. Both numbers are reported,
so the user sees the certified bound and how tight it is.

Closed forms for M = [[a, b], [b, d]]: λ_max = (a + d)/2 + √(((a − d)/2)² + b²),
λ_min = det/λ_max, and, since I − M⁻¹ is symmetric with eigenvalues 1 − 1/λ_max and
1 − 1/λ_min, ‖I − M⁻¹‖_F² = (1 − 1/λ_max)² + (1 − λ_max/det)². The determinant is written
as (A + B) + (−B)(1 − cos²q₂) with both coefficients sums of positive monomials, which keeps
the interval enclosures tight.
"""

from __future__ import annotations

import dataclasses
import hashlib
import heapq
import itertools
import json
import math
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import mpmath
import numpy as np
import sympy as sp

from ..caches import cached, disk_cache_dir
from ..derivation.checks import Check, format_residual
from ..files import write_text
from ..model import paper as dynamics
from ..model.paper import derived_model, model_functions
from ..progress import Progress
from ..scenario import PARAM_NAMES, RobotParams, ScenarioError, UncertaintyBox

__all__ = [
    "Extreme",
    "InertiaBounds",
    "BoundFunction",
    "bound_functions",
    "certify_max",
    "inertia_bounds",
    "check_inertia_bounds",
    "BOUND_RTOL",
]

BOUND_RTOL = 1e-9
"""Branch and bound stops when (certified − sampled) ≤ BOUND_RTOL · max(1, |sampled|)."""

_SAMPLE_ROUNDING_ULPS = 64
"""Rounding allowance of the sampled checks, in units of eps · cond(M) (see
:func:`check_inertia_bounds`)."""

_iv = mpmath.iv

_C = sp.Symbol("c", real=True)
"""cos q₂: M depends on q only through it, and q₂ ∈ [−π, π] is exactly c ∈ [−1, 1]."""


@dataclass(frozen=True)
class BoundFunction:
    """A scalar function of (c, p) with its gradient, as SymPy expressions.

    Parameters
    ----------
    name : str
        What it is, for messages.
    expr : sympy.Expr
        The function.
    gradient : tuple of sympy.Expr
        ∂expr/∂(c, p₁, …, p₉).
    variables : tuple of sympy.Symbol
        (c, p₁, …, p₉).

    Notes
    -----
    Evaluated with outward-rounded intervals by :func:`certify_max`, and with floats at
    sample points.
    """

    name: str
    expr: sp.Expr
    gradient: tuple[sp.Expr, ...]
    variables: tuple[sp.Symbol, ...]


def _evaluate(expr: sp.Expr, env: dict, backend: str, memo: dict | None = None):
    """Evaluate a SymPy tree with mpmath intervals (``iv``) or floats (``float``)."""
    if memo is None:
        memo = {}
    if expr in memo:
        return memo[expr]
    value = _evaluate_node(expr, env, backend, memo)
    memo[expr] = value
    return value


def _evaluate_node(expr: sp.Expr, env: dict, backend: str, memo: dict):
    if expr.is_Symbol:
        return env[expr]
    if expr.is_Number:
        if backend == "iv":
            if expr.is_Integer:
                return _iv.mpf(int(expr))
            return _iv.mpf(int(expr.p)) / _iv.mpf(int(expr.q))
        return float(expr)
    if expr.is_Add:
        args = [_evaluate(a, env, backend, memo) for a in expr.args]
        out = args[0]
        for a in args[1:]:
            out = out + a
        return out
    if expr.is_Mul:
        args = [_evaluate(a, env, backend, memo) for a in expr.args]
        out = args[0]
        for a in args[1:]:
            out = out * a
        return out
    if expr.is_Pow:
        base, exponent = expr.args
        b = _evaluate(base, env, backend, memo)
        if exponent == sp.Rational(1, 2):
            return _iv.sqrt(b) if backend == "iv" else math.sqrt(b)
        if exponent == sp.Rational(-1, 2):
            return 1 / (_iv.sqrt(b) if backend == "iv" else math.sqrt(b))
        if exponent.is_Integer:
            return b ** int(exponent)
        raise ValueError(f"non-integer power {exponent} in a bound function")
    if isinstance(expr, (sp.Abs, sp.sign)):
        # SymPy writes √(k²(1 + c)²) as k·|1 + c| when the parameters substituted make the
        # radicand a perfect square (m₁ = m₂ with point masses at the tips, say); its
        # gradient then holds sign(1 + c), enclosed by [−1, 1] where it may change (the
        # generalised gradient of |·|, for which the mean-value form stays sound)
        (arg,) = expr.args
        a = _evaluate(arg, env, backend, memo)
        if isinstance(expr, sp.Abs):
            return abs(a)
        if backend != "iv":
            return float(np.sign(a))
        if a.a > 0:
            return _iv.mpf(1)
        if a.b < 0:
            return _iv.mpf(-1)
        return _iv.mpf(0) if a.a == 0 and a.b == 0 else _iv.mpf([-1, 1])
    raise ValueError(f"cannot evaluate {type(expr).__name__} in a bound function")


def _even_in_c_form(det: sp.Expr) -> sp.Expr:
    """Write det = A + B c² as (A + B) + (−B)(1 − c²), both coefficients expanded.

    For the two-link arm A + B and −B are sums of monomials with positive coefficients in
    the (positive) parameters, and 1 − c² ≥ 0 on [−1, 1], so interval evaluation of this
    form is free of the cancellation that the expanded polynomial suffers (the c² terms of
    a·d and b² cancel exactly, which interval arithmetic cannot see).
    """
    poly = sp.Poly(det, _C)
    if poly.degree() != 2 or poly.coeff_monomial(_C) != 0:
        return det
    A, B = poly.coeff_monomial(1), poly.coeff_monomial(_C**2)
    return sp.expand(A + B) + sp.expand(-B) * (1 - _C**2)


@cached(maxsize=32)
def bound_functions(fixed: tuple[tuple[str, float], ...] = ()) -> dict[str, BoundFunction]:
    """λ_max(M), −λ_min(M) and ‖I − M⁻¹‖_F² of the derived M, with gradients.

    Parameters
    ----------
    fixed : tuple of (name, value)
        Parameters whose interval is a single point; each is substituted by the exact
        rational value of its binary float, which keeps the bounds rigorous and the
        expressions small.

    Returns
    -------
    dict of str to BoundFunction
        Keys ``lam_max``, ``neg_lam_min``, ``frobenius_sq``; variables are c and the
        parameters not in ``fixed``.

    Notes
    -----
    Built from :func:`flnn_sym.model.paper.derived_model`'s M (not from typed formulas), with
    cos q₂ replaced by c. The determinant is expanded so that the cos q₂ terms that cancel
    in a d − b² do cancel before interval evaluation.
    """
    sym, dyn = derived_model()
    q2 = sym.q[1]
    values = {sym.param(name): sp.Rational(value) for name, value in fixed}
    entries = dyn.M.subs(sp.cos(q2), _C).subs(values)
    if q2 in entries.free_symbols:
        raise ValueError("M depends on q2 other than through cos q2")
    a, b, d = sp.expand(entries[0, 0]), sp.expand(entries[0, 1]), sp.expand(entries[1, 1])
    det = _even_in_c_form(sp.expand(a * d - b**2))
    lam_max = (a + d) / 2 + sp.sqrt(sp.expand((a - d) / 2) ** 2 + b**2)
    variables = (_C, *(p for p in sym.params if p not in values))
    out = {}
    for name, expr in (("lam_max", lam_max), ("neg_lam_min", -det / lam_max),
                       ("frobenius_sq", (1 - 1 / lam_max) ** 2 + (1 - lam_max / det) ** 2)):
        gradient = tuple(sp.diff(expr, v) for v in variables)
        out[name] = BoundFunction(name=name, expr=expr, gradient=gradient, variables=variables)
    return out


@dataclass(frozen=True)
class Extreme:
    """A certified maximum of a function over a box.

    Parameters
    ----------
    certified : float
        Rigorous upper bound on the maximum (interval arithmetic).
    sampled : float
        Largest value found at a point (a lower bound on the maximum).
    argmax : tuple of float
        The point of ``sampled``, in the box coordinates (cos q₂, then the varying parameters).
    boxes : int
        Boxes evaluated.
    converged : bool
        True when the gap met the tolerance before the box budget ran out.

    Notes
    -----
    ``certified`` ≥ the true maximum ≥ ``sampled``; the gap says how tight the bound is.
    """

    certified: float
    sampled: float
    argmax: tuple[float, ...]
    boxes: int
    converged: bool

    @property
    def gap(self) -> float:
        """float : certified − sampled (≥ 0 for a sound enclosure)."""
        return self.certified - self.sampled


def certify_max(
    fn: BoundFunction, lower: np.ndarray, upper: np.ndarray, *, rtol: float = BOUND_RTOL,
    max_boxes: int = 20_000, mean_value: bool = False, progress=None,
) -> Extreme:
    """Certify the maximum of ``fn`` over the box [lower, upper] by branch and bound.

    Parameters
    ----------
    fn : BoundFunction
        The function and its gradient.
    lower, upper : (10,) ndarray
        Box in (cos q₂, parameters...) coordinates.
    rtol : float
        Relative gap at which to stop.
    max_boxes : int
        Budget; when it runs out the result is still sound but ``converged`` is False.
    mean_value : bool
        Also enclose each box by the mean-value form (the function at the centre plus the
        enclosed gradient times the half-widths) and keep the smaller upper bound; it
        converges quadratically where the natural extension suffers from dependency.
    progress : Progress or None
        Receives the progress (:class:`flnn_sym.progress.Progress`): the share of the box's
        volume (relative to the root box) whose upper bound is within the stopping gap of
        the best value, the share of ``max_boxes`` spent, and the bound and the value
        attained so far. None reports nothing.

    Returns
    -------
    Extreme
        Certified bound, sampled extreme and where it sits.

    Notes
    -----
    On each box the gradient is enclosed first (monotonicity test): a coordinate in which
    the function is monotone is fixed at the end that maximises it, which removes the
    clustering of boxes around an optimum on the boundary. The reduced box is then enclosed
    with the natural interval extension. The box with the largest upper bound is split at
    the midpoint of its widest coordinate (relative to the root box); the global bound is the
    largest upper bound still queued, so it only decreases.

    Only the box with the largest bound is split, and it is not yet within the gap, so the
    volume within the gap never shrinks (the threshold only rises with the best value); it
    is all of the box (exactly: every split halves a volume) when the search converges. The
    result does not depend on ``progress``.
    """
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    scale = np.where(upper > lower, upper - lower, 1.0)
    variables = fn.variables

    def env(lo: np.ndarray, hi: np.ndarray) -> dict:
        return {v: _iv.mpf([float(a), float(b)]) for v, a, b in zip(variables, lo, hi,
                                                                      strict=True)}

    def enclose(lo: np.ndarray, hi: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        lo, hi = lo.copy(), hi.copy()
        values, memo = env(lo, hi), {}
        slopes = {}
        for k in np.flatnonzero(hi > lo):
            slope = _evaluate(fn.gradient[k], values, "iv", memo)
            slopes[k] = slope
            if slope.a >= 0:
                lo[k] = hi[k]
            elif slope.b <= 0:
                hi[k] = lo[k]
        values = env(lo, hi)
        natural = float(_evaluate(fn.expr, values, "iv").b)
        if not mean_value:
            return natural, lo, hi
        # mean-value form on the reduced box: f(X) ⊆ f(m) + Σ ∇_k f(X₀)(X_k − m_k), with the
        # gradient enclosed on the unreduced box X₀ ⊇ X (sound, and quadratic in the width)
        mid = 0.5 * (lo + hi)
        form = _evaluate(fn.expr, env(mid, mid), "iv")
        for k, slope in slopes.items():
            if hi[k] > lo[k]:
                form = form + slope * (_iv.mpf([float(lo[k]), float(hi[k])]) - float(mid[k]))
        return min(natural, float(form.b)), lo, hi

    def point(x: np.ndarray) -> float:
        return float(_evaluate(fn.expr, dict(zip(variables, x, strict=True)), "float"))

    def measure() -> tuple[float, float, str]:
        threshold = best + rtol * max(1.0, abs(best))
        return (min(1.0, sum(entry[4] for entry in heap if -entry[0] <= threshold)),
                min(1.0, boxes / max_boxes),
                f"max {fn.name} <= {-heap[0][0]:.4g}, attained {best:.4g}")

    best_x = 0.5 * (lower + upper)
    best = point(best_x)
    top0, lo0, hi0 = enclose(lower, upper)
    # (−bound, insertion counter, box, volume relative to the root box); the counter is
    # unique, so the heap never compares boxes or volumes
    heap = [(-top0, 0, lo0, hi0, 1.0)]
    counter, boxes = 1, 1
    while True:
        top = -heap[0][0]
        _, _, lo, hi, volume = heap[0]
        for candidate in (lo, hi, 0.5 * (lo + hi)):
            v = point(candidate)
            if v > best:
                best, best_x = v, candidate.copy()
        done = top - best <= rtol * max(1.0, abs(best))
        if progress is not None:
            progress(measure, final=done or boxes >= max_boxes)
        if done or boxes >= max_boxes:
            return Extreme(certified=top, sampled=best, argmax=tuple(float(v) for v in best_x),
                           boxes=boxes, converged=done)
        heapq.heappop(heap)
        width = (hi - lo) / scale
        k = int(np.argmax(width))
        mid = 0.5 * (lo[k] + hi[k])
        left_hi, right_lo = hi.copy(), lo.copy()
        left_hi[k], right_lo[k] = mid, mid
        for child_lo, child_hi in ((lo, left_hi), (right_lo, hi)):
            bound, child_lo, child_hi = enclose(child_lo, child_hi)
            heapq.heappush(heap, (-bound, counter, child_lo, child_hi, 0.5 * volume))
            counter += 1
            boxes += 1


@dataclass(frozen=True)
class InertiaBounds:
    """Certified inertia bounds over the uncertainty box and all q₂.

    Parameters
    ----------
    lam_max_M : Extreme
        max λ_max(M).
    lam_min_M : Extreme
        max −λ_min(M) (so ``-certified`` is a certified lower bound on λ_min(M)).
    frobenius_sq : Extreme
        max ‖I − M⁻¹‖_F².
    m : float
        1 / certified max λ_max(M): a certified lower bound on λ_min(M⁻¹), eq. (11).
    c0 : float
        √(certified max ‖I − M⁻¹‖_F²): a certified upper bound, eq. (11).
    m_sampled : float
        1 / sampled max λ_max(M): the attained value.
    c0_sampled : float
        √(sampled max ‖I − M⁻¹‖_F²): the attained value.

    Notes
    -----
    Built by :func:`inertia_bounds` and checked by :func:`check_inertia_bounds`.
    """

    lam_max_M: Extreme
    lam_min_M: Extreme
    frobenius_sq: Extreme
    m: float
    c0: float
    m_sampled: float
    c0_sampled: float


def _box(box: UncertaintyBox) -> tuple[np.ndarray, np.ndarray, tuple[tuple[str, float], ...]]:
    lo, hi = box.lower(), box.upper()
    varying = lo < hi
    fixed = tuple((n, float(v)) for n, v, var in zip(PARAM_NAMES, lo, varying, strict=True)
                  if not var)
    return (np.concatenate([[-1.0], lo[varying]]), np.concatenate([[1.0], hi[varying]]), fixed)


@cached(maxsize=32)
def inertia_bounds(box: UncertaintyBox, rtol: float = BOUND_RTOL) -> InertiaBounds:
    """Certify λ_max(M), λ_min(M), m and c₀ over ``box`` and all q₂ ∈ [−π, π].

    Parameters
    ----------
    box : UncertaintyBox
        The designer's uncertainty box.
    rtol : float
        Relative gap of the branch and bound.

    Returns
    -------
    InertiaBounds
        Certified and sampled values.

    Raises
    ------
    ScenarioError
        When a certified bound is still infinite after the box budget (a box so wide that
        the interval enclosure of λ_max(M) reaches 0): c₀ or m would be unusable.

    Notes
    -----
    Rounding goes the safe way: m is rounded down and c₀ up by one unit in the last place
    after the square root and division in floating point.

    The three certified extremes are stored in a cache file (``$FLNN_SYM_CACHE_DIR``, else
    ``~/.cache/flnn_sym``) keyed by the box, the tolerance and the source of this module and
    of :mod:`flnn_sym.model.paper`, so another process skips the ~10 s branch and bound (its
    progress goes to :func:`flnn_sym.progress.current_log`); set
    ``FLNN_SYM_CACHE_DIR=off`` to always recompute. A changed model or algorithm changes the
    key. A cached certificate is data, not proof: what is read back is re-checked
    (:func:`_recheck`: the attained points reproduce, the gaps are within ``rtol``, no corner
    or the centre of the box exceeds a certified bound), and a file that fails is recomputed
    and overwritten.
    """
    cache = _cache_file(box, rtol)
    from_disk = _read_cache(cache)
    if from_disk is not None and _recheck(from_disk, box, rtol):
        return from_disk
    lo, hi, fixed = _box(box)
    fns = bound_functions(fixed)
    with Progress("inertia bounds c0, m (interval branch and bound over q2 and the arm box)",
                  measure="of the box resolved") as progress:
        lam_max = certify_max(fns["lam_max"], lo, hi, rtol=rtol, progress=progress.part(0, 3))
        lam_min = certify_max(fns["neg_lam_min"], lo, hi, rtol=rtol,
                              progress=progress.part(1, 3))
        frob = certify_max(fns["frobenius_sq"], lo, hi, rtol=rtol,
                           progress=progress.part(2, 3))
    for label, ext in (("lambda_max(M)", lam_max), ("-lambda_min(M)", lam_min),
                       ("||I - M^-1||_F^2", frob)):
        if not math.isfinite(ext.certified):
            raise ScenarioError("robot.uncertainty", f"is too wide for the inertia bounds of "
                                                     f"(11): after {ext.boxes} boxes the "
                                                     f"interval bound on {label} is still "
                                                     f"infinite (c0, m unusable); narrow it")
    bounds = _assemble(lam_max, lam_min, frob)
    _write_cache(cache, bounds)
    return bounds


def _assemble(lam_max: Extreme, lam_min: Extreme, frob: Extreme) -> InertiaBounds:
    m = math.nextafter(1.0 / lam_max.certified, 0.0)
    c0 = math.nextafter(math.sqrt(frob.certified), math.inf)
    return InertiaBounds(lam_max_M=lam_max, lam_min_M=lam_min, frobenius_sq=frob, m=m, c0=c0,
                         m_sampled=1.0 / lam_max.sampled, c0_sampled=math.sqrt(frob.sampled))


def _cache_file(box: UncertaintyBox, rtol: float) -> Path | None:
    root = disk_cache_dir("")
    if root is None:
        return None
    digest = hashlib.sha256()
    digest.update(repr((box, rtol)).encode())
    for module in (__file__, dynamics.__file__):
        digest.update(Path(module).read_bytes())
    return root / f"inertia-{digest.hexdigest()[:32]}.json"


def _read_cache(path: Path | None) -> InertiaBounds | None:
    """Bounds from the disk cache, only when the entry's seal holds
    (:mod:`flnn_sym.proof.seal`): an edited certified value is never read back."""
    from ..proof.seal import seal_holds

    try:
        if path is None or not path.is_file():
            return None
        data = json.loads(path.read_text())
        if not isinstance(data, dict) or not seal_holds(data):
            return None
        parts = [Extreme(certified=float(d["certified"]), sampled=float(d["sampled"]),
                         argmax=tuple(float(v) for v in d["argmax"]), boxes=int(d["boxes"]),
                         converged=bool(d["converged"]))
                 for d in (data["lam_max_M"], data["lam_min_M"], data["frobenius_sq"])]
    except (OSError, ValueError, KeyError, TypeError, RecursionError):   # a corrupted file
        return None
    return _assemble(*parts)


def _point_value(fn: BoundFunction, x: np.ndarray) -> float:
    """``fn`` at the point ``x`` of the box coordinates, in floating point."""
    return float(_evaluate(fn.expr, dict(zip(fn.variables, x, strict=True)), "float"))


_RECHECK_RTOL = 1e-12
"""A cached attained value must reproduce to this relative error (it is the same float
evaluation, so it reproduces exactly on one machine); also the rounding allowed between a
float value at a point and an interval bound."""


def _recheck(bounds: InertiaBounds, box: UncertaintyBox, rtol: float) -> bool:
    """Re-check bounds read from the disk cache against the box; False means recompute.

    For each extreme: its argmax lies in the box and the function there reproduces
    ``sampled`` (so the attained value is real); certified >= sampled, within ``rtol`` when
    converged (so the certified value can only exceed the true maximum by the gap); and no
    corner of the box nor its centre gives a larger value than ``certified``. This costs a
    few dozen float evaluations instead of the branch and bound; it detects an edited or
    corrupted file, though it is not the interval proof itself.
    """
    lo, hi, fixed = _box(box)
    fns = bound_functions(fixed)
    probes = [0.5 * (lo + hi)]
    if lo.size <= 10:
        probes += [np.array(corner) for corner in itertools.product(*zip(lo, hi, strict=True))]
    extremes = (("lam_max", bounds.lam_max_M), ("neg_lam_min", bounds.lam_min_M),
                ("frobenius_sq", bounds.frobenius_sq))
    for name, ext in extremes:
        fn = fns[name]
        x = np.asarray(ext.argmax, dtype=float)
        if (x.shape != lo.shape or not np.all(np.isfinite(x)) or np.any(x < lo)
                or np.any(x > hi)):
            return False
        if not (math.isfinite(ext.certified) and math.isfinite(ext.sampled)):
            return False
        if not math.isclose(_point_value(fn, x), ext.sampled, rel_tol=_RECHECK_RTOL,
                            abs_tol=0.0):
            return False
        rounding = _RECHECK_RTOL * max(1.0, abs(ext.certified))  # float vs interval value
        if not ext.certified >= ext.sampled - rounding:
            return False
        if ext.converged and ext.certified - ext.sampled > rtol * max(1.0, abs(ext.sampled)):
            return False
        if any(_point_value(fn, probe) > ext.certified + rounding for probe in probes):
            return False
    return bounds.lam_max_M.certified > 0 and bounds.frobenius_sq.certified >= 0


def _write_cache(path: Path | None, bounds: InertiaBounds) -> None:
    if path is None:
        return
    from ..proof.seal import sealed

    data = {name: dataclasses.asdict(getattr(bounds, name))
            for name in ("lam_max_M", "lam_min_M", "frobenius_sq")}
    try:
        entry = sealed(data)
        if entry is not None:
            write_text(path, json.dumps(entry))
    except (OSError, ValueError):
        pass  # an unwritable cache only costs time


def check_inertia_bounds(
    bounds: InertiaBounds, box: UncertaintyBox, *, samples: int = 2000, seed: int = 0,
    true_arm: RobotParams | None = None,
) -> list[Check]:
    """Check claimed bounds: rigorously (enclosures) and against the CasADi model at samples.

    Parameters
    ----------
    bounds : InertiaBounds
        The claimed bounds (normally :func:`inertia_bounds`).
    box : UncertaintyBox
        The box they claim to cover.
    samples : int
        Seeded random (q₂, arm) samples, plus every corner of the box at q₂ ∈ {0, π}.
    seed : int
        Seed of :func:`numpy.random.default_rng`.
    true_arm : RobotParams or None
        When given, also check that it lies in the box.

    Returns
    -------
    list of Check
        ``inertia.M_positive_definite``, ``inertia.lam_max_enclosure``,
        ``inertia.c0_enclosure`` (interval); ``inertia.m_sampled``, ``inertia.c0_sampled``
        (sampled, through the independent CasADi M⁻¹ of :mod:`flnn_sym.model.paper`);
        ``inertia.true_arm_in_box``.

    Notes
    -----
    The interval checks pass when the enclosure is at least the sampled extreme, the
    branch and bound converged, and the m and c₀ handed to the controller are on the safe
    side of the certified extremes (exact rational comparison); the sampled checks pass
    when no sample breaks the bound by more than the rounding of its floating-point
    evaluation (64 eps · cond(M), relative; far below the 1e-9 tightness of the bounds).
    """
    checks = []
    lam_min_lower = -bounds.lam_min_M.certified
    checks.append(Check("inertia.M_positive_definite", "(1)", "bound", "interval",
                        lam_min_lower > 0 and bounds.lam_min_M.converged,
                        f"λ_min(M) ≥ {lam_min_lower:.10g} > 0 over the box and all q₂ "
                        f"(attained {-bounds.lam_min_M.sampled:.10g}; "
                        f"{bounds.lam_min_M.boxes} boxes)"))
    # The m and c₀ the controller uses must lie on the safe side of the certified extremes
    # (compared exactly, as rationals): m·max λ_max(M) ≤ 1 and c₀² ≥ max ‖I − M⁻¹‖_F².
    safe = {"inertia.lam_max_enclosure":
            Fraction(bounds.m) * Fraction(bounds.lam_max_M.certified) <= 1,
            "inertia.c0_enclosure":
            Fraction(bounds.c0) ** 2 >= Fraction(bounds.frobenius_sq.certified)}
    for cid, ext, label, used in (
            ("inertia.lam_max_enclosure", bounds.lam_max_M, "λ_max(M)", f"m = {bounds.m!r}"),
            ("inertia.c0_enclosure", bounds.frobenius_sq, "‖I − M⁻¹‖_F²",
             f"c₀ = {bounds.c0!r}")):
        ok = ext.converged and ext.certified >= ext.sampled and safe[cid]
        detail = (f"max {label} ≤ {ext.certified:.12g} (certified), attained "
                  f"{ext.sampled:.12g}, relative gap {_relative_gap(ext.gap, ext.certified)}, "
                  f"{ext.boxes} boxes")
        if not safe[cid]:
            detail += f"; but {used} is not on the safe side of the certified value"
        checks.append(Check(cid, "(11)", "bound", "interval", ok, detail))

    rng = np.random.default_rng(seed)
    lo, hi = box.lower(), box.upper()
    arms = lo + (hi - lo) * rng.random((samples, len(PARAM_NAMES)))
    q2 = rng.uniform(-np.pi, np.pi, samples)
    corners = np.array(np.meshgrid(*[(a, b) for a, b in zip(lo, hi, strict=True)])).reshape(
        len(PARAM_NAMES), -1).T
    arms = np.vstack([arms, corners, corners])
    q2 = np.concatenate([q2, np.zeros(len(corners)), np.full(len(corners), np.pi)])
    fn = model_functions().M_inv.map(len(q2))
    q = np.vstack([np.zeros_like(q2), q2])
    m_inv = np.array(fn(q, arms.T)).reshape(2, len(q2), 2).transpose(1, 0, 2)
    eig = np.linalg.eigvalsh(m_inv)
    eig_min = eig[:, 0]
    frob = np.linalg.norm(np.eye(2) - m_inv, axis=(1, 2))
    # A sample is evaluated in floating point (M⁻¹ as adjugate over determinant), with a
    # relative error of a few eps · cond(M). Where a certified bound is tight to the last
    # bits (an extreme at a corner of the box), that rounding must not count as a violation.
    cond = eig[:, 1] / np.maximum(eig_min, np.finfo(float).tiny)
    rounding = _SAMPLE_ROUNDING_ULPS * np.finfo(float).eps * cond
    ok = bool(np.all(eig_min >= bounds.m * (1 - rounding)))
    checks.append(Check("inertia.m_sampled", "(11)", "bound", "sampled", ok,
                        f"m = {bounds.m:.12g} ≤ λ_min(M⁻¹) at all {len(q2)} samples "
                        f"(smallest {eig_min.min():.12g})" if ok else
                        f"m = {bounds.m:.12g} > λ_min(M⁻¹) = {eig_min.min():.12g} at a sample"))
    ok = bool(np.all(frob <= bounds.c0 * (1 + rounding)))
    checks.append(Check("inertia.c0_sampled", "(11)", "bound", "sampled", ok,
                        f"c₀ = {bounds.c0:.12g} ≥ ‖I − M⁻¹‖_F at all {len(q2)} samples "
                        f"(largest {frob.max():.12g})" if ok else
                        f"c₀ = {bounds.c0:.12g} < ‖I − M⁻¹‖_F = {frob.max():.12g} at a sample"))
    if true_arm is not None:
        inside = box.contains(true_arm)
        checks.append(Check("inertia.true_arm_in_box", "(11)", "bound", "interval", inside,
                            "the true arm lies in the uncertainty box, so c₀ and m cover it"
                            if inside else "the true arm lies outside the uncertainty box"))
    return checks


def _relative_gap(gap: float, value: float) -> str:
    """A certified bound's gap to its attained value, relative, as a round-off-proof text."""
    return format_residual(abs(gap) / max(abs(value), np.finfo(float).tiny)) if gap >= 0 \
        else f"{gap:.3g}"


